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
