"""A tracker with another motion model, in one file: the histogram filter believing that the
opponent stays in its cell half of the time (a random policy stays in about 60% of its steps).

    pursuit-physics --plugin examples/tracker_motion_model.py train --map small --tracker histogram_stay --episodes 300

Importing this file registers the tracker as ``histogram_stay``. The bundled ``histogram``
tracker spreads the opponent evenly over every cell it can reach in a step; the tracking page
compares the two over five seeds (`HistogramTracker.stay` is the one thing that differs).
"""

from __future__ import annotations

import pursuit_physics as pp
from pursuit_physics.sensors import HistogramTracker


class HistogramStay(HistogramTracker):
    """The histogram filter, its opponent staying put with probability 0.5 each step."""

    stay = 0.5


pp.register_tracker("histogram_stay", HistogramStay, replace=True)


if __name__ == "__main__":
    env = pp.PursuitEvasionEnv(map="small", tracker="histogram_stay")
    obs, infos = env.reset(seed=0)
    for _ in range(20):
        obs, rewards, terminations, truncations, infos = env.step({agent: 0 for agent in env.agents})
    belief = infos["pursuer_0"]["belief"]
    print(f"histogram_stay: pursuer_0 observes {obs['pursuer_0']}; its belief sums to {belief.sum():.3f}")
