"""``--launch``: the command prefix of every child of a distributed run (``options.launch_prefix``)."""

from __future__ import annotations

import pytest

from coordinator.cli import main
from coordinator.engines.options import EngineOptions, launch_prefix


def test_placeholders_are_replaced_word_by_word_and_nothing_goes_through_a_shell() -> None:
    words = launch_prefix("ip netns exec 'shoal {name}' {role}-{index} {{x}} $HOME;", "auv", "2", "f2")
    assert words == ["ip", "netns", "exec", "shoal f2", "auv-2", "{x}", "$HOME;"]
    assert launch_prefix("taskset -c {index}", "recorder", "recorder", "recorder")[-1] == "recorder"


@pytest.mark.parametrize(
    ("template", "says"),
    [
        ("", "an empty command prefix"),
        ("ip netns exec shoal-{nam}", "{nam} is not a placeholder"),
        ("taskset -c {index:02d}", "{index:02d} is not a placeholder"),
        ("x {name!r}", "{name!r} is not a placeholder"),
        ("x {}", "{} is not a placeholder"),
        ("x {", "Single '{'"),
        ("x 'y", "No closing quotation"),
    ],
)
def test_a_bad_prefix_is_refused_before_the_run(template: str, says: str) -> None:
    with pytest.raises(ValueError, match="--launch") as exc:
        EngineOptions(launch=template)
    assert says in str(exc.value) and "\n" not in str(exc.value)


def test_the_inprocess_engine_refuses_a_prefix() -> None:
    with pytest.raises(ValueError, match="--launch needs the distributed engine"):
        EngineOptions(engine="inprocess", launch="nice")


def test_the_command_line_says_so_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "case2", "--launch", "ip netns exec {host}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shoal run: --launch") and "{host} is not a placeholder" in err
    assert "\n" not in err
