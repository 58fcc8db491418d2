"""SSGCNet (docs/method.md §3) with the WNFG graph convolution computed in O(N·n).

The WNFG of a window x (docs/method.md §2) links samples i, j with 1 <= |i - j| <= n by the weight
A_ij = (x_i - x_j) / |i - j|. The graph layer h = θᵀA is never built densely:

    h_j = Σ_{1<=k<=n} [θ_{j-k}(x_{j-k} - x_j) + θ_{j+k}(x_{j+k} - x_j)] / k,

terms outside 0..N-1 omitted (here: θ and x zero-padded by n, which makes them vanish).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

#: (in channels, out channels, kernel) of the four convolution blocks.
CONV_BLOCKS = ((1, 8, 3), (8, 16, 3), (16, 32, 9), (32, 32, 9))
#: The weight tensors ADMM prunes (conv and linear weights).
PRUNABLE = ("conv1.weight", "conv2.weight", "conv3.weight", "conv4.weight", "fc1.weight", "fc2.weight")
DOMAINS = ("time", "freq")
SCALINGS = ("raw", "standardize")


def spectrum(x: torch.Tensor) -> torch.Tensor:
    """|FFT(x)| of the last axis (N bins), the frequency-domain input of the WNFG."""
    return torch.fft.fft(x.to(torch.float64)).abs().to(x.dtype)


def graph_conv(x: torch.Tensor, theta: torch.Tensor, n: int) -> torch.Tensor:
    """h = θᵀA for the WNFG of each row of ``x`` (B, N) with neighbourhood field ``n``, in O(N·n)."""
    big_n = x.shape[-1]
    xp = F.pad(x, (n, n))
    tp = F.pad(theta, (n, n))
    h = torch.zeros_like(x)
    for k in range(1, n + 1):
        lo = slice(n - k, n - k + big_n)  # index j - k
        hi = slice(n + k, n + k + big_n)  # index j + k
        h = h + (tp[lo] * (xp[..., lo] - x) + tp[hi] * (xp[..., hi] - x)) / k
    return h


def dense_wnfg(x: torch.Tensor, n: int) -> torch.Tensor:
    """The dense N×N WNFG of one window (tests only; never on a hot path)."""
    big_n = x.shape[-1]
    i = torch.arange(big_n).unsqueeze(1)
    j = torch.arange(big_n).unsqueeze(0)
    d = (i - j).abs()
    link = (d >= 1) & (d <= n)
    a = (x.unsqueeze(1) - x.unsqueeze(0)) / d.clamp(min=1).to(x.dtype)
    return torch.where(link, a, torch.zeros_like(a))


class SSGCNet(nn.Module):
    """WNFG graph convolution, four Conv1d-BN-ReLU-MaxPool blocks, Linear-BN-ReLU-Linear.

    ``classes`` C, window length ``window`` N (256), neighbourhood field ``n`` (10), ``domain``
    "time" or "freq" (the graph on |FFT(x)|), ``scaling`` "raw" (the authors') or "standardize"
    (per window, zero mean and unit variance).
    """

    def __init__(
        self, classes: int, window: int = 256, n: int = 10, domain: str = "time", scaling: str = "raw"
    ) -> None:
        super().__init__()
        if domain not in DOMAINS:
            raise ValueError(f"unknown domain {domain!r}; expected one of {DOMAINS}")
        if scaling not in SCALINGS:
            raise ValueError(f"unknown scaling {scaling!r}; expected one of {SCALINGS}")
        if window % 16 != 0 or window < 16:
            raise ValueError(f"window {window} must be a positive multiple of 16")
        if not 1 <= n < window:
            raise ValueError(f"neighbourhood field {n} is outside 1..{window - 1}")
        self.classes, self.window, self.n, self.domain, self.scaling = classes, window, n, domain, scaling
        self.theta = nn.Parameter(torch.ones(window))
        for i, (cin, cout, k) in enumerate(CONV_BLOCKS, start=1):
            self.add_module(f"conv{i}", nn.Conv1d(cin, cout, k, stride=1, padding=k // 2))
            self.add_module(f"bn{i}", nn.BatchNorm1d(cout))
        self.fc1 = nn.Linear(32 * (window // 16), 64)
        self.bn5 = nn.BatchNorm1d(64)
        self.fc2 = nn.Linear(64, classes)

    def prepare(self, x: torch.Tensor) -> torch.Tensor:
        """Input scaling then the domain transform, (B, N) -> (B, N)."""
        if self.scaling == "standardize":
            x = (x - x.mean(-1, keepdim=True)) / x.std(-1, unbiased=False, keepdim=True).clamp(min=1e-12)
        if self.domain == "freq":
            x = spectrum(x)
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, C) of windows (B, N)."""
        h = graph_conv(self.prepare(x), self.theta, self.n).unsqueeze(1)
        for i in range(1, 5):
            conv, bn = getattr(self, f"conv{i}"), getattr(self, f"bn{i}")
            h = F.max_pool1d(F.relu(bn(conv(h))), 2)
        h = F.relu(self.bn5(self.fc1(h.flatten(1))))
        return self.fc2(h)
