#!/usr/bin/env python3
"""The full-size MPC on the c172 rollout: perceived yaw, requested pose, its axis limits (docs/figures/sweeps/full-size_mpc_c172_rollout.txt)."""
import sys, numpy as np
from motioncue.flight.selection import select_platform
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.cueing.perception import load_perception
from motioncue.cueing.fdm import resolve_scenario
from motioncue.flight.inprocess import fly, summarize
rig = select_platform("full-size")
cfg = load_washout_config("config/platforms/full-size/mpc.yaml")
w = make_washout(cfg, 1/120, rig.platform)
res = fly(resolve_scenario("c172_approach_touchdown"), w, rig.design, rig.platform, **rig.fly_kwargs())
summ, ser = summarize(res, rig.platform, rig.design, load_perception(rig.perception_path), cfg.g_mps2)
t = res.t
a, s = ser["perc_ac_w"][:, 2], ser["perc_sim_w"][:, 2]
print("proj", w.projections, "fail", w.failures)
for k in range(int(22*120), int(34*120), 30):
    p = res.pose_req[k]
    print(f"{t[k]:5.2f} w_ac_yaw {np.rad2deg(res.w_body[k,2]):6.2f} perc ac {np.rad2deg(a[k]):6.2f} sim {np.rad2deg(s[k]):6.2f} | req yaw {np.rad2deg(p[5]):6.2f} x {p[0]:6.3f} y {p[1]:6.3f} pitch {np.rad2deg(p[4]):6.2f} roll {np.rad2deg(p[3]):6.2f}")
print("MPC axis limits (x y z m, roll pitch yaw rad): p_max", w.p_max.round(3), "v_max", w.v_max.round(3), "a_max", w.a_max.round(3))
print("max stroke use", summ["max_stroke_usage"])
