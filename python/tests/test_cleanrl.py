"""CleanRL 1.2.0's ppo_continuous_action.py switched to partial GAE by
examples/python/cleanrl_partial_gae.patch, run on Hopper-v5 for a few thousand steps."""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PATCH = ROOT / "examples" / "python" / "cleanrl_partial_gae.patch"


def patched(tmp_path):
    src = os.environ.get("PGAE_CLEANRL_SCRIPT")
    if not src:
        pytest.skip("PGAE_CLEANRL_SCRIPT is not set (scripts/test-python.sh sets it)")
    dst = tmp_path / "ppo_continuous_action.py"
    dst.write_text(pathlib.Path(src).read_text())
    subprocess.run(["patch", "-s", str(dst), str(PATCH)], check=True)
    return dst


def test_the_patch_is_small():
    added = [l for l in PATCH.read_text().splitlines() if l.startswith("+") and not l.startswith("+++")]
    assert 0 < len(added) <= 20, len(added)


def test_cleanrl_trains_hopper_with_partial_gae_and_the_probe(tmp_path):
    pytest.importorskip("mujoco")
    script = patched(tmp_path)
    rrd = tmp_path / "bias.rrd"
    out = subprocess.run(
        [sys.executable, "-W", "ignore", str(script), "--env-id", "Hopper-v5", "--total-timesteps", "3072",
         "--num-steps", "512", "--num-minibatches", "8", "--update-epochs", "2", "--partial", "256",
         "--cuda", "False", "--seed", "1", "--bias-rerun", f"save={rrd}"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    sps = [l for l in out.stdout.splitlines() if l.startswith("SPS:")]
    assert len(sps) == 3072 // 512, out.stdout[-2000:]
    # The recording holds the probe's bias, read back with Rerun's decoder (examples/rrd_summary.rs):
    # the per-rollout mean |B_t| (one row per rollout) and the per-step B_t of finished episodes.
    summary = os.environ.get("PGAE_RRD_SUMMARY")
    if not summary:
        pytest.skip("PGAE_RRD_SUMMARY is not set (scripts/test-python.sh sets it)")
    read = subprocess.run([summary, str(rrd), "--require", "/bias/mean_abs,/bias/B_t"],
                          capture_output=True, text=True, timeout=120)
    assert read.returncode == 0, read.stdout[-2000:] + read.stderr[-2000:]
    rows = {l.strip().split(":")[0]: int(l.split(":")[1].split()[0]) for l in read.stdout.splitlines()
            if l.strip().startswith("/bias/")}
    assert rows.get("/bias/mean_abs", 0) >= 3 and rows.get("/bias/B_t", 0) >= 100, rows
