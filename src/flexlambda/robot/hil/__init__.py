"""The robot as a real-time hardware stand-in (``flexlambda hil-emulator``)."""
