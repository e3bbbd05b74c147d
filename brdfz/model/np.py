"""The neural-process BRDF model of Zheng et al. (2021), the whole of it in one file.

    observation (x, y) --h--> r_i --mean--> r --a--> (mu, log sigma^2) --> z ~ N(mu, sigma^2)
    (x, z) --g--> y_hat                      (all hidden layers ReLU; g ends in a ReLU too)

x are the 4 angle features and y the mapped RGB values of ``brdfz.mainnet``. Training follows
Algorithm 1 and the ELBO of Eq. 12: for each material a random target set T and a context set
C, a subset of T; z is sampled from the posterior of the targets, and the loss is
    0.5 * ||y_T - g(x_T, z)||^2 / sigma_err  +  KL( N(a(T)) || N(a(C)) )
averaged over the materials of the batch (Sigma_err = sigma_err * I, 0.2 in the paper).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn


@dataclass
class NPConfig:
    latent_dim: int = 7  # size of z; the paper's 7-D latent space
    enc_widths: tuple = (256, 256, 128)  # h: [x(4), y(3)] -> ... -> r_i (last width = r's size)
    agg_widths: tuple = (128, 128)  # a: mean r -> hidden layers -> linear heads mu, log sigma^2
    dec_widths: tuple = (400, 400, 400, 400, 400, 400)  # g: [x(4), z] -> 6 x 400 -> 3 (the paper's)
    sigma_err: float = 0.2  # Sigma_err = sigma_err * I in Eq. 12
    output_bias_init: float = 1.0  # initial bias of g's last layer (mapped values average ~1)
    n_features: int = 4
    n_channels: int = 3

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "NPConfig":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def mlp(widths, final_relu: bool) -> nn.Sequential:
    layers = []
    for i in range(len(widths) - 1):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if i < len(widths) - 2 or final_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class NeuralProcess(nn.Module):
    def __init__(self, cfg: NPConfig):
        super().__init__()
        self.cfg = cfg
        f, c, d = cfg.n_features, cfg.n_channels, cfg.latent_dim
        self.h = mlp((f + c, *cfg.enc_widths), final_relu=True)
        self.a = mlp((cfg.enc_widths[-1], *cfg.agg_widths), final_relu=True)
        self.mu = nn.Linear(cfg.agg_widths[-1], d)
        self.logvar = nn.Linear(cfg.agg_widths[-1], d)
        # The decoder's first layer is split so that z enters as a bias: identical to a dense layer
        # on [x, z], and it lets the exported graph compute z's contribution once per material.
        self.g_x = nn.Linear(f, cfg.dec_widths[0])
        self.g_z = nn.Linear(d, cfg.dec_widths[0], bias=False)
        self.g = mlp(cfg.dec_widths + (c,), final_relu=True)
        # The output ReLU is dead wherever its input is negative; start every channel alive at
        # about the mean mapped value (~1) so that no channel begins with zero gradient.
        nn.init.constant_(self.g[-2].bias, cfg.output_bias_init)

    def encode(self, x: torch.Tensor, y: torch.Tensor, mask: torch.Tensor | None = None):
        """x (B, N, 4), y (B, N, 3) [, mask (B, N) of 0/1] -> mu, logvar (B, d)."""
        r = self.h(torch.cat([x, y], dim=-1))
        if mask is None:
            r = r.mean(dim=1)
        else:
            m = mask.unsqueeze(-1).to(r.dtype)
            r = (r * m).sum(1) / m.sum(1).clamp_min(1.0)
        s = self.a(r)
        return self.mu(s), self.logvar(s)

    def decode(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """x (B, N, 4), z (B, d) -> y_hat (B, N, 3)."""
        h = torch.relu(self.g_x(x) + self.g_z(z).unsqueeze(1))
        return self.g(h)

    def forward(self, x, y, n_context: int, noise: torch.Tensor):
        return self.elbo_loss(x, y, n_context, noise)

    def elbo_loss(self, x, y, n_context: int, noise: torch.Tensor):
        """Eq. 12 with targets = all N points of x, y and context = the first ``n_context`` of them.

        ``noise`` (B, d) is the standard-normal draw of the reparameterization, passed in so that a
        distributed run can reproduce exactly the draws of a single-process run.
        Returns (loss, metrics) with per-target mean squared error for logging.
        """
        mu_t, lv_t = self.encode(x, y)
        mu_c, lv_c = self.encode(x[:, :n_context], y[:, :n_context])
        z = mu_t + torch.exp(0.5 * lv_t) * noise
        y_hat = self.decode(x, z).float()
        sq = ((y_hat - y.float()) ** 2).sum(dim=(1, 2))
        nll = 0.5 * sq / self.cfg.sigma_err
        mu_t, lv_t, mu_c, lv_c = mu_t.float(), lv_t.float(), mu_c.float(), lv_c.float()
        kl = 0.5 * (lv_c - lv_t + (torch.exp(lv_t) + (mu_t - mu_c) ** 2) / torch.exp(lv_c) - 1.0).sum(-1)
        loss = (nll + kl).mean() / x.shape[1]  # per target point: keeps the step size independent of N
        mse = sq.mean() / (x.shape[1] * y.shape[-1])
        return loss, {"mse": mse.detach(), "kl": kl.mean().detach()}
