"""Shared pieces of the negotiation tests."""


class ScriptedAgent:
    """A test agent for :func:`negotiation.negotiate`: it joins, ignores the offers it observes
    and accepts none; a subclass writes ``propose`` (and may override the rest)."""

    def join(self):
        return True

    def observe(self, offer, sender):
        pass

    def respond(self, offer, sender):
        return False
