"""Named settings of the modal method (docs/formulation.md section 12.2).

The paper's setting is a preset for reproducing the paper (its Tables 5 and 7, Fig. 6), not the
default: with 2 modes the verdicts miss every instability a higher mode takes part in. The
commands choose the number of modes by convergence unless told (:mod:`.modal_convergence`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class ModalSetting:
    """The truncations of the modal method: ``modes`` modal coordinates, ``n_fft`` crank angles of
    the eigen sweep, ``harmonics`` N2 in the periodic solutions, ``coef_harmonics`` N1 in the
    coefficient series."""

    modes: int
    n_fft: int
    harmonics: int
    coef_harmonics: int

    def analysis_arguments(self) -> dict:
        """The keyword arguments of :func:`fem_core.stability.analysis.stability_analysis`."""
        return {
            "n_modes": self.modes,
            "n_fft": self.n_fft,
            "n_harmonics": self.harmonics,
            "n_coef_harmonics": self.coef_harmonics,
        }

    def as_dict(self) -> dict:
        return asdict(self)


#: Yu & Cleghorn (2002): 2 modes, N_FFT 1024, N2 = 33, N1 = 16.
PAPER = ModalSetting(modes=2, n_fft=1024, harmonics=33, coef_harmonics=16)
