"""The master: an SSP system's components, their wiring, the coupling algorithms, recording."""
