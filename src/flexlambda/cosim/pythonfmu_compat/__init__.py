"""What pythonfmu's C wrapper needs from the FMUs and hosts of this package.

Every work-around here was written against one pythonfmu version, named
once: ``WRITTEN_FOR``. ``wrapper_guard`` balances the wrapper's reference
bug and its exit-time release; ``_batch_calls`` (kernel/batch_calls.c) gives
the wrapper a get/set in C for a repeated batch; ``launcher`` puts a binary in
front of the wrapper that says what the FMU needs in a host that is not Python.

Nothing heavy is imported here: bundled FMUs import this package in hosts
that may have only numpy and scipy.
"""
WRITTEN_FOR = "0.7.0"


def installed_version() -> str | None:
    """The installed pythonfmu's version, None when it is not installed."""
    try:
        import pythonfmu
    except ImportError:
        return None
    return getattr(pythonfmu, "__version__", None)


def needs_workarounds() -> bool:
    """Whether the installed pythonfmu is the version these work-arounds were written for."""
    return installed_version() == WRITTEN_FOR
