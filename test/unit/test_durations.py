"""The one duration a prompt states, read for the grammar (``models.lm.durations``)."""

import pytest

from hoigpt_ros.models.lm.durations import duration_in_text

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("text, seconds", [
    ("Pick up the mug and put it back down, for 10 seconds.", 10.0),
    ("A 6-second lift of the box.", 6.0), ("Raise it over half a minute.", 30.0),
    ("Tilt the bottle for 2.5 s", 2.5), ("open the laptop (8s)", 8.0),
    ("It takes twelve seconds.", 12.0), ("Hold it up for a minute.", 60.0),
    ("Turn it for one and a half minutes", 90.0), ("Duration: 8 s.", 8.0),
    ("shake it in ten secs", 10.0), ("FOR 4 SECONDS lift it", 4.0),
    ("Turn it one minute and a half", 90.0), ("Shake it for a minute and a half", 90.0),
    ("for 2.5s.", 2.5), ("5 cm in 2 seconds", 2.0)])
def test_a_stated_duration_is_read(text, seconds):
    assert duration_in_text(text) == pytest.approx(seconds)


@pytest.mark.parametrize("text", [
    "Pick up the mug.", "", "Grab a second mug and lift it.", "rotate it 3 times",
    "show me 3 sides of the box", "Lift it for a few seconds.",
    "hold it for 2 seconds, then put it down over 5 seconds", "one s at a time",
    "lift it 0 seconds",
    # ranges, joined numbers and signs: None rather than the last number
    "lift it for 1,5 s", "for twenty-five seconds", "for twenty five seconds",
    "for 2-3 seconds", "for about 4\u20135 seconds", "for 2 to 3 seconds",
    "for 3 1/2 seconds", "lift for -5 seconds",
    # delays, periods, shares, comparisons and other units are not the motion's length
    "after 3 seconds lift it", "wait 10 seconds, then lift", "every 2 seconds shake it",
    "shake it 3 times, 2 seconds each", "for 2 seconds per lift", "3 seconds slower",
    "for 1 hour 5 seconds", "hold 500 ms",
    # words that only look like units
    "use the 2 secondary handles", "in a minute lift it", "the 3s model", "iPhone 6s pro",
    "move the minute hand a minute"])
def test_no_single_duration_reads_none(text):
    assert duration_in_text(text) is None
