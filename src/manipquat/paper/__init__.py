"""The paper's formulas in plain numpy: the reference every compiled kernel is tested against.

* :mod:`~manipquat.paper.tracking`: error quaternions μ, μ*, δω, Δω and the error
  equations (1.3)–(1.22);
* :mod:`~manipquat.paper.laws`: the correction laws (2.6)/(2.7), (3.2)/(3.3), (3.12) as pure
  functions of the full state;
* :mod:`~manipquat.paper.response`: the closed form of (2.2)/(2.3), gains from (ω_n, ζ) or a
  settling time;
* :mod:`~manipquat.paper.wrist`: the three-revolute wrist, (3.7)–(3.11) and Remark 6.
"""

from . import laws, response, tracking, wrist

__all__ = ["laws", "response", "tracking", "wrist"]
