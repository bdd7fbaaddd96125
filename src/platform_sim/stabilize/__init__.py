"""The platform on a moving base, closed loop, scored as a camera sees it (CONVENTIONS §9).

Data flow: :mod:`.disturbances` (the prescribed base motion ψ(t), z(t)) →
:mod:`.moving_base` (the analytic model on that base) and :mod:`.base_model` (the MuJoCo
model whose base DOFs are driven along it).
"""
