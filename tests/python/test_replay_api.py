"""slipbench.replay (issue 24, point 6: the notebook replays the worst run):
the run made again equals the trajectory the results file stored and the
file `slipbench replay` writes, and bad input is refused as the CLI refuses
it."""

import numpy as np
import pytest

import slipbench


@pytest.fixture(scope="module")
def results(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("replay_api") / "r.h5"
    cli("run", "--runs", 30, "--force", "--out", out, "--quiet")
    return out


def test_replay_reproduces_the_stored_run_and_the_cli(results, cli, tmp_path):
    stored = slipbench.read_runs(results).attrs["slipbench"]["trajectories"]
    k = stored[0]
    traj = slipbench.replay(results, k, tmp_path / "py.h5")
    assert traj.replay["stored"] and traj.replay["differing"] == []
    assert traj.replay["identical"] is True
    kept = slipbench.read_trajectory(results, run=k)  # written when the study ran
    cli("replay", results, "--run", k, "--out", tmp_path / "cli.h5")
    by_cli = slipbench.read_trajectory(tmp_path / "cli.h5")
    for c in traj.keys():
        np.testing.assert_array_equal(traj[c], kept[c], err_msg=c)
        np.testing.assert_array_equal(traj[c], by_cli[c], err_msg=c)
    assert traj.replay["outcome"] == kept.record["outcome"]


def test_replay_refuses_what_the_cli_refuses(results, tmp_path):
    with pytest.raises(ValueError, match="run"):
        slipbench.replay(results, 10**6, tmp_path / "x.h5")
    slipbench.replay(results, 0, tmp_path / "y.h5")
    with pytest.raises((ValueError, OSError)):  # an existing out without force
        slipbench.replay(results, 0, tmp_path / "y.h5")
    slipbench.replay(results, 0, tmp_path / "y.h5", force=True)
    with pytest.raises(TypeError):
        slipbench.replay(results, True, tmp_path / "z.h5")
