"""Policy pieces for the group layout of `NavEnv` and `PettingZooWrapper`.

The robot's actor and the obstacles' behaviour are two `TensorDictModule`s in one
`TensorDictSequential`: the actor writes ("robot", "action"), the obstacle module reads
("obstacle", "observation") and writes ("obstacle", "action"). Which obstacle module runs is
configuration, never a code change: a registered name (`marl_nav.policies.OBSTACLE_POLICIES`:
"random_walk", "stationary", "chase"), the path of a learned policy saved as an `ObstacleMLP`
checkpoint (`save_obstacle_policy`; loaded with `torch.load(weights_only=True)`), or an import
reference "package.module:attr" to any other behaviour (an `ObstaclePolicy`, an `nn.Module`
from observations (..., K, 8 + k) to sub-moves (..., K, k), or a `TensorDictModule`; a class is
instantiated without arguments).
"""

from __future__ import annotations

import importlib
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.modules import MLP

from marl_nav.models import ObstacleMLP, sample_submoves, save_obstacle_policy  # noqa: F401 - re-exported
from marl_nav.models import load_obstacle_policy as load_module
from marl_nav.policies import OBSTACLE_POLICIES, ObstaclePolicy, obstacle_policy
from marl_nav.policies.obstacles import MIX_PREFIX

ObstacleSpec = str | Path | ObstaclePolicy | TensorDictModuleBase | torch.nn.Module


class StackedMLP(torch.nn.Module):
    """N independent MLPs, one per lane, as stacked parameters evaluated by one batched matmul per layer.

    Built from N `torchrl.modules.MLP`s of one shape (ReLU between the linear layers, as
    `marl_nav.models.q_network` makes them): layer j of lane i is `weights[j][i]` (out, in) and
    `biases[j][i]` (1, out). Input (..., N, in) -> output (..., N, out); lane i reads and writes
    only its own slice, so the lanes never mix. `lane(i)` gives lane i back as a plain MLP (what
    model.pt stores), `set_lane(i, mlp)` loads one into it.

    TorchRL's `MultiAgentMLP(share_params=False)` computes the same thing through `torch.vmap`
    over its parameters' `to_module`, which `torch.compile` does not trace through: its compiled
    DQN update measured 4.1 CPU ms against 1.0 ms here (`benchmarks/train_throughput.py --floor`).
    """

    def __init__(self, nets: list[MLP]):
        super().__init__()
        layers = [[m for m in net.modules() if isinstance(m, torch.nn.Linear)] for net in nets]
        if not layers or any(len(lane) != len(layers[0]) for lane in layers):
            raise ValueError("StackedMLP needs one or more MLPs of the same depth")
        depth = len(layers[0])
        self.n_lanes = len(nets)
        self.sizes = [layers[0][0].in_features] + [layer.out_features for layer in layers[0]]
        self.weights = torch.nn.ParameterList(
            torch.nn.Parameter(torch.stack([lane[j].weight.detach() for lane in layers]).clone()) for j in range(depth)
        )
        self.biases = torch.nn.ParameterList(
            torch.nn.Parameter(torch.stack([lane[j].bias.detach()[None] for lane in layers]).clone())
            for j in range(depth)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead, n = x.shape[:-2], x.shape[-2]
        h = x.reshape(-1, n, x.shape[-1]).transpose(0, 1)  # (N, batch, in)
        last = len(self.weights) - 1
        for j in range(last):
            h = torch.relu(torch.baddbmm(self.biases[j], h, self.weights[j].transpose(1, 2)))
        # The output layer's bias enters as one more input row of ones: its gradient is then a
        # batched matmul like the weights', which sums each lane's batch in the same order
        # whatever N (a sum over the batch dim of the gradient does not: lanes would differ from
        # a single run in the last bits).
        ones = torch.ones_like(h[..., :1])
        w = torch.cat([self.weights[last].transpose(1, 2), self.biases[last]], 1)  # (N, hidden + 1, out)
        h = torch.bmm(torch.cat([h, ones], -1), w).transpose(0, 1)
        return h.reshape(*lead, n, h.shape[-1])

    def lane(self, i: int) -> MLP:
        """Lane i as a plain MLP (a copy of its weights), in eval mode."""
        net = MLP(
            in_features=self.sizes[0],
            out_features=self.sizes[-1],
            num_cells=self.sizes[1:-1],
            activation_class=torch.nn.ReLU,
        )
        linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            for layer, w, b in zip(linears, self.weights, self.biases, strict=True):
                layer.weight.copy_(w[i])
                layer.bias.copy_(b[i, 0])
        return net.eval()

    def set_lane(self, i: int, net: torch.nn.Module) -> None:
        """Load the weights of an MLP of the same shape into lane i."""
        linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
        if [linears[0].in_features] + [m.out_features for m in linears] != self.sizes:
            raise ValueError(f"an MLP of sizes {self.sizes} is needed for a lane")
        with torch.no_grad():
            for layer, w, b in zip(linears, self.weights, self.biases, strict=True):
                w[i].copy_(layer.weight)
                b[i, 0].copy_(layer.bias)


class ObstacleModule(TensorDictModuleBase):
    """Runs an obstacle behaviour on (group, "observation"), writes (group, "action").

    `behaviour` is an `ObstaclePolicy` (its `torch_forward`) or an `nn.Module`, both from
    observations (..., K, 8 + k) to sub-moves (..., K, k). Unlike a plain `TensorDictModule`, it
    writes its output tensor directly: tensordict 0.14's generic write path looks up optional
    packages on every call (about 50 us per output key), a large share of a step at B = 1.
    """

    def __init__(self, behaviour: ObstaclePolicy | torch.nn.Module, group: str = "obstacle"):
        super().__init__()
        if getattr(behaviour, "needs_state", False):
            raise ValueError(
                f"obstacle policy {behaviour.name!r} reads the core state (a mixture's episode key, a learned"
                " policy's waypoint), which a tensordict does not hold; let the env drive the obstacles:"
                " NavEnv(..., obstacle_policy=...) and no obstacle module in the policy"
            )
        if isinstance(behaviour, torch.nn.Module):
            self.net = behaviour  # registered: its parameters follow .to() and state_dict()
            self.policy = None
        else:
            self.net, self.policy = None, behaviour
        self.behaviour_name = getattr(behaviour, "name", type(behaviour).__name__)
        self.in_keys, self.out_keys = [(group, "observation")], [(group, "action")]

    def forward(self, tensordict):
        obs = tensordict.get(self.in_keys[0])
        action = self.net(obs) if self.net is not None else self.policy.torch_forward(obs)
        tensordict.set(self.out_keys[0], action)
        return tensordict

    def extra_repr(self) -> str:
        return f"behaviour={self.behaviour_name}, in_keys={self.in_keys}, out_keys={self.out_keys}"


def direct_writes(module: TensorDictModuleBase) -> TensorDictModuleBase:
    """`module` with every `TensorDictModule` inside it writing its output tensors directly.

    Same results; it skips tensordict 0.14's per-call lookup of optional packages on each output
    key (about 50 us each), a large share of a B = 1 step loop. Returns `module` (changed in
    place). It replaces `TensorDictModule._write_to_tensordict` per instance (the signature of
    tensordict 0.14.3, which we pin); anything but plain tensors goes through the original.
    """
    for sub in module.modules():
        if isinstance(sub, TensorDictModule) and not getattr(sub, "_direct_writes", False):
            sub._write_to_tensordict = _direct_write.__get__(sub)
            sub._direct_writes = True
    return module


def _direct_write(self, tensordict, tensors, tensordict_out=None, out_keys=None):
    out_keys = self.out_keys_source if out_keys is None else out_keys
    if len(tensors) != len(out_keys) or not all(isinstance(t, torch.Tensor) for t in tensors):
        return type(self)._write_to_tensordict(self, tensordict, tensors, tensordict_out, out_keys)
    if tensordict_out is None:
        if self.inplace is True:
            tensordict_out = tensordict
        else:
            tensordict_out = tensordict.empty() if self.inplace == "empty" else TensorDict()
    for key, tensor in zip(out_keys, tensors, strict=True):
        if key != "_":
            tensordict_out.set(key, tensor)
    return tensordict_out


def obstacle_module(policy: ObstacleSpec = "random_walk", group: str = "obstacle") -> TensorDictModuleBase:
    """The obstacles' behaviour as a module reading (group, "observation"), writing (group, "action").

    `policy` is one of:
    - a registered name ("random_walk", "stationary", "chase") or an `ObstaclePolicy`: scripted;
    - the path of an `ObstacleMLP` checkpoint written by `save_obstacle_policy` (a learned policy);
    - an import reference "package.module:attr" naming an `ObstaclePolicy`, an `nn.Module` from
      observations (..., K, 8 + k) to sub-moves (..., K, k) or a `TensorDictModule` (a class is
      instantiated without arguments);
    - a `TensorDictModule` (returned as is) or an `nn.Module` from observations to sub-moves.
    """
    if isinstance(policy, TensorDictModuleBase):
        return policy
    if isinstance(policy, (ObstaclePolicy, torch.nn.Module)):
        return ObstacleModule(policy, group)
    if isinstance(policy, str) and (policy in OBSTACLE_POLICIES or policy.startswith(MIX_PREFIX)):
        return ObstacleModule(obstacle_policy(policy), group)
    if isinstance(policy, str) and is_import_reference(policy):
        return obstacle_module(_import(policy), group)
    path = Path(policy)
    if not path.suffix and not path.exists():
        raise ValueError(
            f"unknown obstacle policy {str(policy)!r}; allowed: {', '.join(sorted(OBSTACLE_POLICIES))}"
            ", the path of a saved ObstacleMLP (.pt) or an import reference 'package.module:attr'"
        )
    return ObstacleModule(load_module(path), group)


def is_import_reference(spec) -> bool:
    """`spec` is a "package.module:attr" reference (not a name, a `mix:` or an existing path)."""
    return isinstance(spec, str) and ":" in spec and not spec.startswith(MIX_PREFIX) and not Path(spec).exists()


def _import(reference: str):
    module_name, _, attr = reference.partition(":")
    try:
        target = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"obstacle policy {reference!r}: cannot import it: {err}") from None
    if isinstance(target, type):
        target = target()
    if not isinstance(target, (ObstaclePolicy, torch.nn.Module)):
        raise ValueError(
            f"obstacle policy {reference!r} is a {type(target).__name__}; allowed: an ObstaclePolicy, an nn.Module"
            " or a TensorDictModule"
        )
    return target


def make_policy(
    robot_actor: TensorDictModuleBase,
    obstacle: ObstacleSpec | None = "random_walk",
) -> TensorDictSequential:
    """The joint policy: `robot_actor` (writes ("robot", "action")), then the obstacles' module.

    `obstacle` is anything `obstacle_module` accepts; None leaves the obstacles out (NavEnv then
    moves them with its scenario's obstacle policy; PettingZooWrapper needs their action).
    """
    if obstacle is None:
        return TensorDictSequential(robot_actor)
    return TensorDictSequential(robot_actor, obstacle_module(obstacle))


# ---------------------------------------------------------------------------------------------
# Learning obstacle policies (MAPPO, `marl_nav.rl.train_obstacles`)


class SubMoves(torch.distributions.Independent):
    """The distribution of one obstacle's k sub-moves: k independent categoricals over the 5 moves
    (logits (..., k, 5)), one event per obstacle (`log_prob` and `entropy` sum over the k).

    `sample()` draws by inverse CDF with the observation's noise values (..., k)
    (`marl_nav.models.sample_submoves`), as the saved `ObstacleMLP` acts: the episode seed fixes
    every draw, in training and wherever the policy runs later. `deterministic_sample` is the same
    draw (the noise is the policy's randomness; there is no separate greedy mode).
    """

    def __init__(self, logits: torch.Tensor, noise: torch.Tensor, validate_args=None):
        super().__init__(torch.distributions.Categorical(logits=logits), 1, validate_args=validate_args)
        self.noise = noise

    def sample(self, sample_shape=torch.Size()):  # noqa: B008 - torch's own signature
        if sample_shape != torch.Size():
            raise ValueError("SubMoves draws one sample per noise value; sample_shape must be empty")
        with torch.no_grad():
            return sample_submoves(self.base_dist.logits, self.noise)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.sample()


class ObstacleActorNet(torch.nn.Module):
    """The obstacles' actor network: (..., K, 8 + k + e) observations -> sub-move logits
    (..., K, k, 5) and the noise values (..., K, k) the draw uses.

    A `MultiAgentMLP` over each obstacle's features (its observation without the noise), with
    shared parameters (one MLP for all K, the default) or independent ones (`share_params=False`).
    `to_obstacle_mlp` copies it into the `ObstacleMLP` that is saved and plugs in elsewhere.
    """

    def __init__(self, speed: int, n_agents: int, hidden, share_params: bool = True, extra_obs: int = 0, objective=""):
        super().__init__()
        from torchrl.modules import MultiAgentMLP

        self.template = ObstacleMLP(speed, hidden, None if share_params else n_agents, extra_obs, objective)
        n_in = self.template.obs_dim - speed
        self.share_params, self.n_agents = share_params, n_agents
        self.mlp = MultiAgentMLP(
            n_in, speed * 5, n_agents, centralized=False, share_params=share_params, num_cells=list(hidden),
            activation_class=torch.nn.Tanh,
        )  # fmt: skip

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        t = self.template
        t._check(obs)
        return self.mlp(t.features(obs)).unflatten(-1, (t.speed, 5)), t.noise(obs)

    def to_obstacle_mlp(self) -> ObstacleMLP:
        """The deployable copy: an `ObstacleMLP` with these weights (its logits equal this net's)."""
        state = {k: v.detach().clone() for k, v in self.mlp.state_dict().items()}
        if self.share_params:  # one MLP: the plain MLP's parameter names
            state = {k.removeprefix("params."): v for k, v in state.items()}
        module = ObstacleMLP(
            self.template.speed, self.template.hidden, self.template.n_agents, self.template.extra_obs,
            self.template.objective,
        )  # fmt: skip
        module.net.load_state_dict(state)
        return module.eval()


class CentralCritic(torch.nn.Module):
    """Each obstacle's value from its own observation and a centralized input (MAPPO's
    agent-specific global state): (..., K, d) observations [+ (..., S) global state] -> (..., K, 1).

    `central="observations"`: every obstacle's observation, concatenated, joins each obstacle's own;
    `central="none"`: its own observation only (independent critics: IPPO).
    """

    def __init__(self, obs_dim: int, n_agents: int, hidden, share_params: bool = True, central: str = "observations"):
        super().__init__()
        from torchrl.modules import MultiAgentMLP

        self.central, self.n_agents = central, n_agents
        n_in = obs_dim + (obs_dim * n_agents if central == "observations" else 0)
        self.mlp = MultiAgentMLP(
            n_in, 1, n_agents, centralized=False, share_params=share_params, num_cells=list(hidden),
            activation_class=torch.nn.Tanh,
        )  # fmt: skip

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.central == "observations":
            everyone = obs.flatten(-2).unsqueeze(-2).expand(*obs.shape[:-1], -1)
            obs = torch.cat([obs, everyone], -1)
        return self.mlp(obs)
