"""Model-predictive washout: minimise the perceived-cue error within the platform's limits (OSQP).

The prediction model (continuous, ZOH-discretised per horizon step) has 27 states:

* the platform's pose offset ``p`` (x, y, z in m; roll, pitch, yaw in rad; platform frame, from
  neutral) and its rates ``v``, driven by the decision variables, the six accelerations ``u``
  (m/s^2, rad/s^2): double integrators;
* the simulator's perceived signals through the vestibular models of config/perception.yaml:
  otolith (2 states per axis) on the cabin specific-force deviation, linearised at neutral,
  ``f = [u_x + h a_pitch - g pitch, u_y - h a_roll + g roll, u_z]`` (h: the pilot's head height
  above the platform frame, gravity entering through the tilt: tilt coordination comes out of the
  optimisation), and canals (3 states per axis) on the rotation rates ``v_rot``.

The aircraft's perceived signals come from the same vestibular models run on the aircraft's
(scaled) specific force and rates. The future is unknown in a live simulator: the prediction over
the horizon holds the current aircraft motion (``predictor.kind: hold``), lets it decay to
zero with a configured time constant (``decay``), or holds its slow part (a low-pass of the past
input) and lets the rest decay (``split``), optionally compared ``lead_s`` ahead of the plan (the
platform's latency); the scenario's future is never used. Where the source is JSBSim,
``lookahead`` takes the source's forecast instead (:mod:`motioncue.cueing.lookahead`: the aircraft's
own flight model flown ahead from its current state with its controls held, made at the sample of
every solve and handed over with :meth:`MPCWashout.take_forecast`), trusted with weight
``exp(-t / lookahead_trust_s)`` at t into the plan and the split extrapolation with the rest; a
solve without one predicts as split does (``forecast_misses``).

Cost per horizon step: perceived-error weights (per channel, normalised by the perception
thresholds; optionally scaled by the aircraft's past cue per channel, ``weights.adaptive``),
washout to neutral (pose and rate weights, optionally a terminal pose weight), acceleration
weights, optionally the cabin's own force and rate error (``weights.tracking``), and a slack
penalty. Constraints: per-axis excursion, velocity and acceleration; the legs' lengths and speeds
through the IK Jacobian linearised about the current pose (updated every ``solver.relinearize_s``: same
sparsity, new values); the static hold voltage |G (L - L_neutral)| (linear in the leg lengths, so through
the same Jacobian) where the platform has a linear model; the tilt rate (the platform's roll/pitch rate beyond the band between rest and the
aircraft's own rate) below the rotation threshold; and zero rates at the horizon's end, so the plan can always stop inside
the stroke. Leg, hold-voltage and tilt-rate rows are softened by one slack per step (never infeasible from a
state the linearisation puts just outside).

The QP is solved with OSQP every ``1 / solve_rate_hz`` (fixed P, or new P values with the
adaptive weights; q, l, u and the Jacobian values updated; warm start; the first solve of a run
gets ten times the iterations), and its first acceleration is applied until the next solve. In
real time (the zenoh stage) a solve is also bounded in time: OSQP stops so that the solve ends
within the time budget (``solver.time_budget_s``, default a quarter of the solve period; counted in
``timeouts``), and the stopped plan is applied only under ``solver.accept_feasible`` with its
constraints met. If a solve fails or times out unaccepted, the washout brakes the platform to
neutral (a critically damped, limited fade) and counts it (``failures``); the next good solve
takes over again. A usable solution that took longer than the budget is applied and counted
(``overruns``): the solve has blocked the step already, and braking would only discard it. Outputs are always finite and inside the configured excursion (a plan
that an extreme input pushed past the softened bounds is projected back onto them, counted in
``projections``); the workspace clamp downstream still guarantees every platform limit.

The parts, one responsibility each: :mod:`.config` (the YAML schema, :class:`MPCConfig`),
:mod:`.model` (the prediction model and the aircraft's vestibular model, discretised per horizon
step), :mod:`.linearise` (the per-axis limits and the leg and hold-voltage rows' linearisation
through the analytic leg Jacobian), :mod:`.qp` (the QP's rows and cost, OSQP, the time budget and
the solve counts) and :mod:`.washout` (:class:`MPCWashout`, which ties them per FDM period).
"""

from motioncue.cueing.washout.mpc.config import (AXES, CHANNELS, Adaptive, Limits, MPCConfig, PerAxis, PerAxisLimit,
                                                 PerChannel, Predictor, Solver, Weights)
from motioncue.cueing.washout.mpc.linearise import leg_jacobian, platform_axis_limits
from motioncue.cueing.washout.mpc.model import NC, NO, NP, NU, NV, NX, _first_order_chain, _vestibular
from motioncue.cueing.washout.mpc.washout import MPCWashout

__all__ = ["AXES", "CHANNELS", "Adaptive", "Limits", "MPCConfig", "MPCWashout", "NC", "NO", "NP", "NU", "NV", "NX",
           "PerAxis", "PerAxisLimit", "PerChannel", "Predictor", "Solver", "Weights", "_first_order_chain",
           "_vestibular", "leg_jacobian", "platform_axis_limits"]
