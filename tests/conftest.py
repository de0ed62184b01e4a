"""Shared pytest fixtures."""
import pytest


@pytest.fixture
def one_torch_thread():
    """Tiny networks gain nothing from threads; one thread keeps timings stable on a busy box."""
    import torch
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session", autouse=True)
def runtime_as_entry_points():
    """The process settings every entry point applies (``configure_runtime``): tests that build
    trainers directly then run under the same numerics (denormals flushed) as the CLI and the
    study workers they are compared with."""
    from hev_ems_agent.runtime import configure_runtime
    configure_runtime()
    yield
