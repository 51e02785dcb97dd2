"""Method "iterative": local search over (controller, Lyapunov matrix) by LMIs (errata
remedy 4); every iterate is re-checked with numpy.

A_cl = Â + B̂ K Ĉ with K = [[D_C, C_C], [B_C, A_C]] (eq. 20) is affine in the controller,
and the Lemma 2 / Lemma 3 matrix L(A_cl, X) (eq. 13, 16) is affine in A_cl and in X.  So

- P-step (controller fixed): max t s.t. L(A_cl,v, X) ≼ −tI at every vertex v,
  I ≼ X ≼ κI (full X; the normalisation bounds the condition number, so t < 0 still
  measures how far the loop is from a certificate instead of letting X go singular);
- K-step (X fixed): max t s.t. L(Â_v + B̂_v K Ĉ, X) ≼ −tI at every vertex, ‖K‖₂ <= bound;
- joint step: both at once on a convex inner approximation of the bilinear term
  (Young's inequality, see :meth:`steps.Problem.joint_step`), used when alternating stalls.

Each step keeps the previous point feasible, so t never decreases; t > 0 is a common-X
vertex certificate.  All steps use cutting planes over the vertices (solve on a few,
re-check all with numpy, add the most violated); boxes with more than ``vertex_limit``
vertices use the norm bound with a diagonal multiplier (what ``folmi.verify`` uses
there) and plain alternation.  The start is the best of: user-given controllers
(``initial``), one-shot methods, and a cheap Nelder–Mead search for a controller that is
Matignon-stable at the vertices; a few of them are screened by a P-step.

Modules: :mod:`.seeds` (surrogate, seed search), :mod:`.steps` (P/K/joint steps),
:mod:`.continuation` (local search, radius continuation), :mod:`.driver` (the method).
"""

from .driver import design_iterative
from .seeds import seed_search, surrogate, surrogates

__all__ = ["design_iterative", "seed_search", "surrogate", "surrogates"]
