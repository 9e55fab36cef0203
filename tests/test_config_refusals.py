"""Values that pass the schema's types but cannot work: each refused in one line before any work,
and in a sweep before its first job."""
import pytest

from torchrl_mbae.pipeline.config import ConfigError, check_overrides, compose_config, validate_config


@pytest.mark.parametrize("overrides, message", [
    (["algo.gamma=1.0"], r"^algo.gamma=1.0 is invalid: must be below 1 with replay_buffer.reward_discount_scale=true"),
    (["replay_buffer.reward_bounds=[-1e39,1e39]"], r"^replay_buffer.reward_bounds=\[-1e\+39, 1e\+39\] is invalid: must lie within ±3.4e38"),
    (["env.state_bounds=[-1e39,1e39]"], r"^env.state_bounds=\[-1e\+39, 1e\+39\] is invalid: must lie within ±3.4e38"),
    (["seed=99999999999999999999999"], r"^seed=99999999999999999999999 is invalid: must be at most 4294957295"),
    (["env=membrane_target", "+env.kwargs.bogus=1"], r"^env.kwargs=\{.*'bogus': 1\} is invalid: has no argument 'bogus': MembraneTarget-v0 takes "),
    (["env=membrane_target", "+eval.env_kwargs.bogus=1"],
     r"^eval.env_kwargs=\{'bogus': 1\} is invalid: has no argument 'bogus': MembraneTarget-v0 takes distance_weight, obs_noise_std"),
    (["replay_buffer.size=1000000000000"], r"^replay_buffer.size=1000000000000 is invalid: needs at least 59604.6 GiB of memory"),
    (["collector.frames_per_batch=1000000000"], r"^collector.frames_per_batch=1000000000 is invalid: must not exceed collector.total_frames=300000$"),
    (["collector.total_frames=2000"], r"^collector.total_frames=2000 is invalid: the run would make no update, since its first collector.init_random_frames=5000"),
    (["env=membrane_hw_target", "env.port=/dev/null"], r"^env.port='/dev/null' is invalid: is a mem device, not a serial port or a pseudo-terminal$"),
    (["env=membrane_hw_target", "env.port=socket://"], r"^env.port='socket://' is invalid: a socket:// URL needs a host and a port"),
    (["logger.exp_name=../../escape_logs"], r"^logger.exp_name='../../escape_logs' is invalid: must be a folder inside the run directory"),
])
def test_a_value_that_would_fail_later_is_one_line_now(overrides, message):
    with pytest.raises(ConfigError, match=message) as raised:
        validate_config(compose_config(overrides))
    assert "\n" not in str(raised.value)


def test_a_sweep_refuses_its_second_job_before_its_first():
    with pytest.raises(ConfigError, match=r"^algo.gamma=1.0 is invalid"):
        check_overrides(["algo.gamma=0.5,1.0"], multirun=True)
