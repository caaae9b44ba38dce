"""A plugin whose sensor raises at every measurement: the tests' broken third-party code."""

import pursuit_physics as pp


class BrokenSensor(pp.Sensor):
    n_values = 2

    def measure(self, view):
        raise RuntimeError("broken")


pp.register_sensor("broken_plugin_test", BrokenSensor, replace=True)
