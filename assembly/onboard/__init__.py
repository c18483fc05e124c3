"""What flies on each aircraft: its navigation state, what it has heard, its decisions.

The onboard boundary (docs/model.md, "Onboard autonomy"): an aircraft's decisions read its
own navigation state and the messages it has received, never the fleet's true state. The
fleet is simulated as arrays, so the onboard code is vectorised: row i of every array it is
handed holds what aircraft i knows (its own state in row i of a fleet array, its beliefs in
row i of an (N, N, ...) array), and nothing else. ``tests/test_onboard.py`` checks the
boundary: these modules import nothing of the world (the FDMs, the air, the network, the
mission), and a message lost or delayed changes a receiver's decisions exactly as a real one
would.

Modules
-------
navigation
    The own navigation state: the velocity vector it reports.
coordination
    The coordination table each aircraft keeps and sends (arrivals, phases, remaining path,
    compression start, position and velocity of every aircraft it has heard of, directly or by
    relay), and the newest-report merge of what it receives.
law
    The interface of a user's guidance law for one aircraft (``[guidance] law``, docs/laws.md):
    :class:`Law` (the protocol), :class:`OwnState`, :class:`Inbox` and :class:`Report` (what it
    reads), :class:`Commands` (what it returns), :class:`LawContext`, :class:`LawError`;
    re-exported here.
law_fleet
    One such law per aircraft, called once per guidance step on its own state and inbox.
external_law
    A law that flies the commands set from outside (the environment's actions, ``assembly.env``).

The phase machine (:mod:`assembly.phases`) and the guidance laws (:mod:`assembly.guidance`,
:mod:`assembly.guidance_kernel`, :mod:`assembly.consensus`) are onboard code too: they take
the own states, the beliefs and the coordination table, and the world (:mod:`assembly.relay`,
:mod:`assembly.comms`) carries the messages between them.
"""

from assembly.onboard.law import Commands, Inbox, Law, LawContext, LawError, OwnState, Report

# the law interface (assembly.onboard.law); the other modules are imported by name:
# assembly.onboard.coordination, ...
__all__ = ["Law", "LawContext", "OwnState", "Report", "Inbox", "Commands", "LawError"]
