"""fem_core: Yu & Cleghorn's (2002) finite-element stability analysis of flexible four-bars.

The pieces, in the order the method uses them:

* :mod:`fem_core.mechanism` - the :class:`Mechanism` description (TOML, SI units)
* :mod:`fem_core.kinematics` - rigid-body angles, normalised rates and accelerations
* :mod:`fem_core.elements` - element formulations by name (the paper's 3-node element, Hermite)
* :mod:`fem_core.assembly` - link matrices, joints, q_full = T(phi2) q_r, reduced M_r, K_r
* :mod:`fem_core.eigen` / :mod:`fem_core.substructure` - eigenanalysis over the crank cycle
* :mod:`fem_core.forces` - rigid-body dynamic force analysis (axial forces, crank torque)
* :mod:`fem_core.modal` - motion-dependent matrices (eq. 22) and the modal reduction (eq. 32)
* :mod:`fem_core.stability` - harmonic balance, Floquet (modal and nodal), ranges, chart
* :mod:`fem_core.fourier` - harmonics and periodic derivatives
"""

from .errors import FourbarInputError, MechanismError
from .mechanism import Link, Mechanism, PinMasses, load_mechanism

__all__ = ["FourbarInputError", "Link", "Mechanism", "MechanismError", "PinMasses", "load_mechanism"]
