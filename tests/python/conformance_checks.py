"""What a conformance script observed and which of its expectations failed; printed as one
JSON object by the scripts that use it (roboclaw_conformance.py, arduino_conformance.py)."""


class Checks:
    def __init__(self):
        self.failures = []
        self.observed = {}

    def see(self, name, value):
        self.observed[name] = value
        return value

    def expect(self, ok, what):
        if not ok:
            self.failures.append(what)
