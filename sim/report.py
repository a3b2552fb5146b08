"""The end of a whole-system run (sim/system.py): summary figures, plots, summary.json."""
from __future__ import annotations

import json
import os
import re

import numpy as np

__all__ = ["summarise", "step_figures"]


def step_figures(text, target):
    """`step` console output (t_ms position lines) -> rise time 10-90 %, overshoot, final error."""
    rows = [tuple(map(int, l.split())) for l in text.splitlines() if re.fullmatch(r"\d+ -?\d+", l.strip())]
    if len(rows) < 3:
        return None
    t, x = np.array(rows, float).T
    x0, span = x[0], target - x[0]
    if span == 0:
        return None
    u = (x - x0) / span
    def first(level):
        i = np.flatnonzero(u >= level)
        return float(t[i[0]]) if len(i) else None
    t10, t90 = first(0.1), first(0.9)
    return {"t_ms": t.tolist(), "position": x.tolist(), "target": target,
            "rise_10_90_ms": None if t10 is None or t90 is None else t90 - t10,
            "overshoot_pct": float(max(0.0, (u.max() - 1) * 100)),
            "final": float(x[-1]), "final_error": float(target - x[-1])}


def _counts(text, station):
    m = re.search(rf"station {station}: [^,]*, (\d+) good / (\d+) bad", text or "")
    return (int(m.group(1)), int(m.group(2))) if m else (None, None)


def summarise(scene, session, rec, rx, answers, results, wall, duration, step_cmd, target, log):
    P = np.array(rec["poses"]) if rec["poses"] else np.zeros((0, 12))
    err = np.linalg.norm(P[:, 5:8], axis=1) if len(P) else np.zeros(0)
    lat = (P[:, 1] - P[:, 0]) * 1e3 if len(P) else np.zeros(0)
    tracked = (duration - rec["first_track"]) if rec["first_track"] else 0.0
    rates = (rec["samples"] / tracked).tolist() if tracked > 0 else []
    used = [int(c) for c in scene.obj.channels]
    step = step_figures(answers.get(step_cmd, ""), target)
    ootx = {}
    for s, name in ((0, "A"), (1, "B")):
        good, bad = _counts(answers.get("lh ootx"), name)
        info = session.cal.get(s)
        ootx[name] = {"scene_id": scene.ootx_ids.get(s), "decoded_id": info.id if info else None,
                      "host_frames": session.ootx_frames.get(s, 0), "gateware_good": good,
                      "gateware_bad": bad, "scene_corrupt_frames": scene.corrupt.get(s, 0)}
    summ = {
        "scene": scene.path, "duration_s": duration, "wall_s": round(wall, 1),
        "sensors": len(scene.obj), "poses": int(len(P)),
        "located_at_s": session.located_at, "events": session.events,
        "pose_rmse_mm": float(np.sqrt(np.mean(err ** 2))) if len(err) else None,
        "pose_max_mm": float(err.max()) if len(err) else None,
        "rot_rmse_deg": float(np.sqrt(np.mean(P[:, 8] ** 2))) if len(P) else None,
        "light_to_pose_ms_mean": float(lat.mean()) if len(lat) else None,
        "light_to_pose_ms_p95": float(np.percentile(lat, 95)) if len(lat) else None,
        "angle_rate_hz": {str(c): round(rates[c], 1) for c in used} if rates else {},
        "moving_poses": int(np.sum(P[:, 0] > scene.rest_until_s)) if len(P) else 0,
        "ootx": ootx, "udp": dict(rx.parser.stats), "words": dict(rx.decoder.stats),
        "rejected": dict(session.tracker.rejected) if session.tracker else {},
        "motor_step": step, "lh_rejects": (answers.get("lh rejects") or "").strip(),
    }
    with open(os.path.join(results, "summary.json"), "w") as f:
        json.dump(summ, f, indent=1)
    np.savetxt(os.path.join(results, "poses.csv"), P, delimiter=",", fmt="%.6f",
               header="t_s,t_pub_s,x,y,z,ex_mm,ey_mm,ez_mm,rot_err_deg,true_x,true_y,true_z")
    plots = _plots(P, step, results)
    log("[demo] summary")
    for name, o in ootx.items():
        log(f"  OOTX {name}: scene id 0x{o['scene_id']:08X}, decoded "
            + (f"0x{o['decoded_id']:08X}" if o["decoded_id"] is not None else "none")
            + ("; gateware counters not read (console left to the user)" if o["gateware_good"] is None
               else f"; gateware {o['gateware_good']} good / {o['gateware_bad']} bad frames")
            + f" (scene sent {o['scene_corrupt_frames']} corrupted first)")
    if len(P):
        log(f"  poses {len(P)} ({summ['moving_poses']} while moving), error RMSE "
            f"{summ['pose_rmse_mm']:.2f} mm, max {summ['pose_max_mm']:.2f} mm, rotation RMSE "
            f"{summ['rot_rmse_deg']:.3f} deg")
        log(f"  light-to-pose latency (simulated) mean {summ['light_to_pose_ms_mean']:.1f} ms, "
            f"p95 {summ['light_to_pose_ms_p95']:.1f} ms")
    else:
        log("  no pose published")
    if rates:
        r = [rates[c] for c in used]
        log(f"  angle updates per sensor {min(r):.0f}..{max(r):.0f} /s (4 sweeps x 30 Hz = 120 max)")
    if step:
        log(f"  motor 0 step to {target}: rise {step['rise_10_90_ms']} ms, overshoot "
            f"{step['overshoot_pct']:.1f} %, final {step['final']:.0f}")
    log(f"  wall time {wall:.0f} s; files: {os.path.join(results, 'summary.json')}, "
        + ", ".join(plots))
    return summ


def _plots(P, step, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = []
    if len(P):
        fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for i, n in enumerate("xyz"):
            ax[i].plot(P[:, 0], P[:, 9 + i], "k-", lw=1, label="truth (scene)")
            ax[i].plot(P[:, 0], P[:, 2 + i], "r.", ms=3, label="tracker (live)")
            ax[i].set_ylabel(f"{n} [m]")
        ax[0].legend(loc="best")
        ax[2].set_xlabel("simulated time [s]")
        fig.suptitle("Tracked object: live tracker vs. scene truth")
        out.append(os.path.join(results, "trajectory.png"))
        fig.savefig(out[-1], dpi=90)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(P[:, 0], np.linalg.norm(P[:, 5:8], axis=1), "b.-", ms=3)
        ax.set_xlabel("simulated time [s]")
        ax.set_ylabel("position error [mm]")
        ax.set_title("Pose error against the scene")
        out.append(os.path.join(results, "error.png"))
        fig.savefig(out[-1], dpi=90)
        plt.close(fig)
    if step:
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(step["t_ms"], step["position"], "g.-", label="position")
        ax.axhline(step["target"], color="k", ls="--", label="setpoint")
        ax.set_xlabel("time after the step [ms]")
        ax.set_ylabel("motor 0 position")
        ax.legend(loc="best")
        ax.set_title("MyoControl position step (virtual board)")
        out.append(os.path.join(results, "motor_step.png"))
        fig.savefig(out[-1], dpi=90)
        plt.close(fig)
    return out
