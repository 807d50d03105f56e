"""``fourbar report``: the paper reproduced and fem_core cross-checked against Exudyn, as a
Markdown report with its figures (PNG) and tables (CSV, JSON), headed by a table of checks.

Stages (each with a progress bar on stderr):

1. fem_core against the paper: Table 3 (both element formulations, Exudyn, ANSYS), Table 4
   (the sine column's shift shown), Fig. 5 (frequencies over the cycle, Exudyn markers), Fig. 7
   (mode shapes of case 3), Tables 5 and 7 (critical running speeds, Floquet-classified ranges,
   the discrepancy analysis of case 4), Fig. 6 (the stability chart of case 2).
2. Exudyn frequencies against fem_core's mesh-converged ones, cases 1-4 at four crank angles.
3. Exudyn growth rates (linear-stability mode) at speeds chosen from fem_core's own ranges and
   gaps, against a converged Floquet reference and the paper's 2-mode setting; Floquet curves;
   the full model's validity map. All Exudyn runs and Floquet curve chunks go through one
   executor (process pool or Dask) and are written to JSONL files as they finish, so an
   interrupted report resumes (``--fresh`` starts over). The sweep is planned right after the
   paper's tables and runs in the background (:mod:`.background`) while this process computes
   the paper fit, the damping survival and stage 2; the summary's rows keep their order.
4. For the designer: the forced response against the full model, a design map, the ranges that
   survive damping. Their Exudyn runs and the map need nothing of the other stages, so they are
   handed to the executor before stage 1 (``sections.STARTED``) and only read here.

Profiles: ``quick`` (the test suite runs it: a few Exudyn speeds per case, growth runs only at
case 4's widest chosen unstable range, none at the stable speeds; the multiplier runs judge
every chosen speed; section 7's two-scale fit under the paper's rule only), ``default`` and
``full`` (denser curves and more speeds).

Layout: :mod:`.profile` (every run setting), :mod:`.checks` (the summary's rows),
:mod:`.rows` (typed CSV rows), :mod:`.writer` (files, CSV, JSON, Markdown assembly),
:mod:`.plan` (stage 3's sweep), :mod:`.background` (running it beside stage 1),
:mod:`.sections` (one module per section, in print order), :mod:`.core` (the stages and
``run_report``).
"""

from .checks import Check
from .core import Report, run_report
from .plan import FloquetCurveTask
from .profile import PROFILES, Profile
from .sections import SECTION_TITLES, SECTIONS

GROWTH_CASES = Profile.growth_cases

__all__ = [
    "GROWTH_CASES",
    "PROFILES",
    "SECTIONS",
    "SECTION_TITLES",
    "Check",
    "FloquetCurveTask",
    "Profile",
    "Report",
    "run_report",
]
