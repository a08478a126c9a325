"""The training configuration: one YAML file in ``train/``, validated field by field.

Each section is a documented pydantic model, so a typo or a bad value is reported with its field
and line (exit code 2) like a recipe. :func:`rsl_rl_config` turns it into the nested dictionary
rsl-rl expects, with the project's own components picked by ``class_name``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, field_validator, model_validator

from glasstwin.engines import CONTACT_ENGINES, EngineName
from glasstwin.errors import GlasstwinError
from glasstwin.policies import SCRIPTED
from glasstwin.recipe.loading import read_text_file, validate_yaml_model


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class EnvConfig(_Strict):
    n_cells: int = Field(768, gt=0, description="Cells simulated side by side (one PPO environment each).")
    episode_hours: float = Field(0.25, gt=0, description="Simulated hours per episode; the end is a truncation.")
    nthread: int = Field(0, ge=0, description="Native threads for the physics (0: one per CPU core).")
    engine: EngineName = Field(
        "timed",
        description="Engine of the training cells: 'physics' (contact physics, the truth), 'timed' (each action "
        "takes the duration measured on the physics engine; microseconds per decision, never loses glass) or "
        "'warp' (the physics engine on MuJoCo Warp, for thousands of cells on a GPU; docs/scale.md). "
        "Greedy evaluations run on runner.eval_engine.",
    )
    masked: bool = Field(
        True,
        description="Give invalid actions zero probability. False is the paper's set-up: every action may "
        "be chosen and invalid ones cost rewards.invalid_action.",
    )
    random_start_decisions: int = Field(
        0,
        ge=0,
        description="Begin each episode after 0..N uniformly random valid actions (a mid-run state with "
        "glass already in the cell) instead of from the empty cell. 0: always start empty.",
    )
    observation: Literal["compact", "full"] | None = Field(
        "compact",
        description="Override the recipe's observation set (null: the recipe's). The timed engine needs compact.",
    )
    process_time_scale: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None,
        description="Randomise the recipe: each training episode multiplies every process time of its cell by a "
        "factor drawn uniformly from [low, high] (e.g. [0.8, 1.2]), so the brain holds up when process times "
        "change. Null: the recipe's times. Evaluations always use the recipe's times.",
    )

    @model_validator(mode="after")
    def _scale_range(self) -> EnvConfig:
        if self.process_time_scale is not None and self.process_time_scale[0] > self.process_time_scale[1]:
            raise ValueError("process_time_scale: low must not exceed high")
        return self


class AlgorithmConfig(_Strict):
    learning_rate: float = Field(3e-4, gt=0, description="Adam step size (adapted when schedule is adaptive).")
    num_learning_epochs: int = Field(4, gt=0, description="Passes over each rollout.")
    num_mini_batches: int = Field(4, gt=0, description="Minibatches per pass (rollout size / minibatch size).")
    clip_param: float = Field(0.2, gt=0, description="PPO ratio clip (the paper's epsilon).")
    gamma: float = Field(
        0.99,
        gt=0,
        le=1,
        description="Discount per decision, or per discount_unit_s of simulated time when that is set.",
    )
    discount_unit_s: float | None = Field(
        1.0, gt=0, description="Semi-Markov discount: gamma ** (step duration / this). Null: per decision."
    )
    reward_rate_baseline: bool = Field(
        False,
        description="Charge each step the reward per simulated second of the recent rollouts (a moving average) "
        "times its duration, an average-reward return: schedules rank by their rate whatever gamma (docs/training.md).",
    )
    lam: float = Field(0.95, ge=0, le=1, description="GAE lambda.")
    value_loss_coef: float = Field(1.0, ge=0, description="Weight of the value loss.")
    entropy_coef: float = Field(
        0.2,
        ge=0,
        description="Entropy bonus (the paper's beta). Advantages are normalised to unit spread, so 0.01 hardly "
        "counts: 0.2 keeps the learner exploring past its first schedule (docs/training.md).",
    )
    entropy_coef_final: float | None = Field(
        None,
        ge=0,
        description="Entropy bonus after entropy_decay_iterations, reached linearly from entropy_coef: explore "
        "first, then let the policy settle on what it found. Null: entropy_coef throughout.",
    )
    entropy_decay_iterations: int = Field(200, gt=0, description="PPO iterations over which the bonus decays.")
    max_grad_norm: float = Field(1.0, gt=0, description="Gradient clip.")
    schedule: Literal["adaptive", "fixed"] = Field("fixed", description="Learning-rate schedule.")
    desired_kl: float = Field(0.01, gt=0, description="Target KL for the adaptive schedule.")

    def entropy_coef_at(self, iteration: int) -> float:
        """The entropy bonus of the update after ``iteration`` PPO iterations (the decay, if any, is linear)."""
        if self.entropy_coef_final is None:
            return self.entropy_coef
        done = min(iteration / self.entropy_decay_iterations, 1.0)
        return self.entropy_coef + done * (self.entropy_coef_final - self.entropy_coef)


class NetworkConfig(_Strict):
    hidden_dims: list[int] = Field([128, 128], min_length=1, description="MLP hidden layer widths.")
    activation: Literal["elu", "relu", "tanh", "selu", "gelu"] = Field("tanh", description="MLP activation.")
    obs_normalization: bool = Field(True, description="Normalise observations with running statistics.")


class ImitationConfig(_Strict):
    teacher: str | None = Field(
        "best",
        description="Warm start: clone a scripted dispatcher before PPO (swap and fetch-ahead fall back to "
        "backward on one hand). 'best': the scripted dispatcher that delivers most on the recipe, no glass "
        "lost first, over an hour of the timed engine (the run's summary names it); on a deterministic cell "
        "the searched best cycle is a candidate too ('lookahead:rules=cycle', docs/lookahead.md). 'lookahead' (or "
        "'lookahead:key=value,...', docs/lookahead.md): the look-ahead dispatcher, which costs tens to hundreds "
        "of ms per decision it labels. Null: PPO from random weights.",
    )
    steps_per_cell: int = Field(
        256,
        gt=0,
        description="Decisions each training cell makes under the teacher, from an empty cell. Enough to reach "
        "the steady state and its cleanings: 32 cover only the first minutes, and the clone of swap fitted on "
        "them reached 0-58 % of the ceiling on the hard layouts instead of swap's 75-92 %.",
    )
    decisions: int = Field(
        8192, gt=0, description="Teacher decisions the actor and critic are fitted on, drawn at random from that record."
    )
    warm_members: int | None = Field(
        1,
        ge=1,
        description="With runner.population > 1: how many members (the first ones) start from the teacher's clone; "
        "the others learn from random weights. Null: every member. A clone holds its learner near the teacher's "
        "schedule; from random weights a learner can find a better one, or none on a cell whose random play "
        "only scraps glass (residency). Ignored without a teacher.",
    )
    dagger_rounds: int = Field(
        2,
        ge=0,
        description="After the first fit, records in which the clone drives the cells greedily and the teacher "
        "labels each decision (DAgger), each followed by a fit on everything recorded so far. Each round costs "
        "about what the first record did (steps_per_cell decisions per cell). A clone drifts into states its "
        "teacher never visits, and there it has learned nothing: on faults the clone of fetch-ahead delivered "
        "60 % of the ceiling where its teacher delivers 92 %.",
    )
    epochs: int = Field(20, gt=0, description="Passes over the demonstrations (in each fit).")
    batch_size: int = Field(512, gt=0, description="Minibatch size for the cloning loss.")
    learning_rate: float = Field(1e-3, gt=0, description="Adam step size for cloning.")

    @field_validator("teacher")
    @classmethod
    def _known_teacher(cls, teacher: str | None) -> str | None:
        from glasstwin.runs.lookahead import is_lookahead, parse_spec

        if teacher is None or teacher in (*SCRIPTED, "best"):
            return teacher
        if is_lookahead(teacher):
            try:
                parse_spec(teacher, "imitation.teacher")  # a bad spec is refused with its key named
            except GlasstwinError as exc:
                raise ValueError(str(exc)) from None
            return teacher
        raise ValueError(f"'{teacher}' is not a teacher; choose one of: {', '.join(SCRIPTED)}, best, lookahead[:...]")


class RunnerConfig(_Strict):
    iterations: int = Field(3000, gt=0, description="PPO iterations (overridden by --iterations).")
    population: int = Field(
        3,
        ge=1,
        description="Independent learners trained side by side, each on env.n_cells / population cells with its own "
        "seed; the brain is the member with the best greedy evaluation. PPO from random weights can settle in a "
        "slower schedule on some seeds: several members make the run's result not depend on one.",
    )
    num_steps_per_env: int = Field(32, gt=0, description="Decisions per cell per iteration.")
    save_interval: int = Field(20, gt=0, description="Iterations between checkpoints.")
    eval_interval: int = Field(10, gt=0, description="Iterations between greedy evaluations.")
    eval_hours: float = Field(1.0, gt=0, description="Simulated hours per evaluation cell.")
    eval_cells: int = Field(
        16,
        gt=0,
        description="Cells per evaluation (each its own seed of arrivals, process times and faults). Cells run side "
        "by side, so 16 cost about 1.5 times what 4 do on the timed engine. On faults 4 cells x 1 h picked a "
        "checkpoint at 94.6 % that delivered 81.5 % on five evaluation seeds, where 16 cells ranked the clone it "
        "came from (84.8 % against 82.1 %) first.",
    )
    stall_after_s: float = Field(
        600.0,
        gt=0,
        description="An evaluation cell is stalled when its robot went this long (simulated seconds) without a get "
        "or a put (time while a chamber is down counts only where the robot kept turning: metrics/kpis.py: "
        "longest_stall_s); a brain with fewer stalled cells is picked before one that loses "
        "less or delivers more. A greedy brain can lock itself in a loop after a state it never met in training "
        "(on faults, a brain that had stranded its robot turned between three chambers to the end of the run).",
    )
    eval_engine: EngineName = Field(
        "timed",
        description="Engine of the greedy evaluations that pick the brain (evaluate the brain on physics afterwards "
        "with glasstwin eval).",
    )
    record_evals: bool = Field(
        False,
        description="Write a Rerun recording of each evaluation's first cell to recordings/iter_NNNN.rrd "
        "(needs eval_engine: physics).",
    )

    @model_validator(mode="after")
    def _recordable(self) -> RunnerConfig:
        if self.record_evals and self.eval_engine not in CONTACT_ENGINES:
            raise ValueError("record_evals: a recording needs the physics engine; set eval_engine: physics")
        return self


class TrainConfig(_Strict):
    description: str = Field("", description="What this configuration is for.")
    env: EnvConfig = EnvConfig()
    algorithm: AlgorithmConfig = AlgorithmConfig()
    actor: NetworkConfig = NetworkConfig()
    critic: NetworkConfig = NetworkConfig()
    imitation: ImitationConfig = ImitationConfig()
    runner: RunnerConfig = RunnerConfig()

    @model_validator(mode="after")
    def _warm_members(self) -> TrainConfig:
        warm = self.imitation.warm_members
        if warm is not None and self.imitation.teacher is not None and warm > self.runner.population:
            raise ValueError(
                f"imitation.warm_members: {warm} is more than the {self.runner.population} members (runner.population)"
            )
        return self

    def member_config(self, warm: bool) -> TrainConfig:
        """The configuration of one population member: its share of the cells, with or without the teacher."""
        member = self.model_copy(deep=True)
        member.runner.population = 1
        member.env.n_cells = max(1, self.env.n_cells // self.runner.population)
        member.imitation.warm_members = None
        if not warm:
            member.imitation.teacher = None
        return member

    def warm_member(self, i: int) -> bool:
        """Whether population member ``i`` starts from the teacher's clone (the first ``warm_members``)."""
        warm = self.imitation.warm_members
        return self.imitation.teacher is not None and (warm is None or i < warm)


def load_train_config(path: str | Path | None) -> TrainConfig:
    """The configuration in ``path``; without one, the defaults (the same as train/recommended.yaml)."""
    if path is None:
        return TrainConfig()
    text = read_text_file(path, "training configuration")
    return validate_yaml_model(text, str(path), TrainConfig, "a training configuration")  # type: ignore[return-value]


def rsl_rl_config(cfg: TrainConfig, n_choices: int) -> dict:
    """The nested dictionary rsl-rl's PPO is built from; our pieces are picked by ``class_name``."""
    alg = cfg.algorithm.model_dump(exclude={"entropy_coef_final", "entropy_decay_iterations"})  # the trainer's schedule
    return {
        "algorithm": {"class_name": "glasstwin.training.ppo:SemiMarkovPPO", **alg, "rnd_cfg": None, "symmetry_cfg": None},
        "actor": {
            "class_name": "glasstwin.training.model:MaskedMLPModel",
            **cfg.actor.model_dump(),
            "masked": cfg.env.masked,
            "distribution_cfg": {
                "class_name": "glasstwin.training.distribution:MaskedCategorical",
                "num_choices": n_choices,
            },
        },
        "critic": {"class_name": "rsl_rl.models:MLPModel", **cfg.critic.model_dump()},
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "num_steps_per_env": cfg.runner.num_steps_per_env,
        "save_interval": cfg.runner.save_interval,
        "multi_gpu": None,
    }
