"""The platform on a moving base, closed loop, scored as a camera sees it (CONVENTIONS §9).

Data flow: :mod:`.disturbances` (the prescribed base motion ψ(t), z(t)) →
:mod:`.moving_base` (the analytic model on that base) and :mod:`.base_model` (the MuJoCo
model whose base DOFs are driven along it) → :mod:`.controllers` (designed on the
linearization, or on an MJCF file through :mod:`.design_model`) and :mod:`.sensors` →
:mod:`.loop` (the discrete closed loop, one rollout per control period) →
:mod:`.metrics` (what the camera sees), :mod:`.rejection` (the sweep against the linear
prediction), :mod:`.montecarlo` → :mod:`.bench` (one command run), :mod:`.report` and
:mod:`.animation` (its files).
"""
