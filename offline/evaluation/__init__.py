"""Evaluation of DCoPilot against baselines on held-out specifications (issue 6; paper section V).

``python -m offline.evaluation evaluate --family a --budget quick --out results`` runs the methods (one
module each: pid, fixed_drl, oracle, cpn, ablation, piecewise, dcopilot, mpc) on the protocol of
:mod:`offline.evaluation.protocol`, writes raw episode results, the Table I analogue (Markdown + CSV) and
the figures (PNG). See docs/evaluation.md.
"""
