"""Components in another process or on another machine: the protocol, its server and client,
and a real-time hardware stand-in served like any FMU."""
