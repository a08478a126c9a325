"""Population training past one machine: each member of a population a Ray actor (``glasstwin train --ray``).

:class:`~glasstwin.training.population.PopulationTrainer` trains its members in this process, one iteration
each in turn. :class:`RayPopulationTrainer` is the same run with each member's :class:`Trainer` living in a
Ray actor of its own (one CPU each, on this machine or a cluster's), every member's iteration of a round run
at once. Everything else is the population's: the same run folder (each actor writes its member's folder,
so the members need a file system they share with the driver: one machine, or a cluster's shared disk), the
same checkpoints and ``--resume``, the same selection of the best member and the same brain files.

A member's actor answers each call with a snapshot of what the population reads of a member (its iteration,
best evaluation, history, counters), which :class:`RemoteMember` holds in the driver. The imitation phase's
progress is not reported while the actors clone their teachers (a report cannot cross to the driver).
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

from glasstwin.runs.sweep_runner import ray_start
from glasstwin.training.population import MemberSpec, PopulationTrainer, make_member


class MemberActor:
    """One member's :class:`Trainer` in a Ray actor; every call returns the member's snapshot."""

    def __init__(self, *spec) -> None:
        self.member = make_member(*spec)

    def snapshot(self) -> dict:
        m = self.member
        return {
            "iteration": m.iteration,
            "best": m.best,
            "history": m.history,
            "seed": m.seed,
            "teacher": m.teacher,
            "imitation": m.imitation,
            "wall_s": m.wall_s,
            "out": m.out,
            "cfg": m.cfg,
            "recipe": m.recipe,
            "observation": m.observation,
            "bound": m.bound,
            "env": {
                "decisions_total": m.env.decisions_total,
                "sim_s_total": m.env.sim_s_total,
                "obs_size": m.env.obs_size,
                "n_choices": m.env.n_choices,
            },
        }

    def warm_start(self) -> dict:
        self.member.warm_start(None)
        return self.snapshot()

    def iterate(self, total: int) -> tuple[dict, dict]:
        return self.member.iterate(total), self.snapshot()

    def close_run(self) -> dict:
        self.member.close_run()
        return self.snapshot()

    def finish(self, stopped: str) -> tuple[dict, dict]:
        return self.member.finish(stopped), self.snapshot()


class RemoteMember:
    """What the population reads of a member, from its actor's last snapshot."""

    def __init__(self, actor, snapshot: dict) -> None:
        self.actor = actor
        self.update(snapshot)

    def update(self, snapshot: dict) -> None:
        for key, value in snapshot.items():
            setattr(self, key, SimpleNamespace(**value) if key == "env" else value)
        self.scene = None  # the compiled scene stays in the actor (MuJoCo's model does not cross)


class RayPopulationTrainer(PopulationTrainer):
    """A :class:`PopulationTrainer` whose members are Ray actors; ``address`` as ``sweep --ray-address``."""

    def __init__(self, *args, address: str | None = None, **kwargs) -> None:
        self.started_ray = ray_start(address)  # first: a missing Ray or an address nobody answers is named at once
        super().__init__(*args, **kwargs)

    def _make_members(self, specs: list[MemberSpec]) -> list[RemoteMember]:
        import ray

        actor = ray.remote(num_cpus=1)(MemberActor)
        actors = [actor.remote(*spec) for spec in specs]
        snapshots = ray.get([a.snapshot.remote() for a in actors])
        return [RemoteMember(a, s) for a, s in zip(actors, snapshots, strict=True)]

    def _each(self, call: Callable, members: list[RemoteMember]) -> list:
        """``call(actor)`` on every member at once; each member takes its new snapshot, the results are returned."""
        import ray

        answers = ray.get([call(m.actor) for m in members])
        out = []
        for m, answer in zip(members, answers, strict=True):
            result, snapshot = answer if isinstance(answer, tuple) else (None, answer)
            m.update(snapshot)
            out.append(result)
        return out

    def _warm_start(self, report: Callable[[dict], None] | None) -> None:
        self._each(lambda a: a.warm_start.remote(), self.members)

    def _round(self, total: int) -> list[dict]:
        return self._each(lambda a: a.iterate.remote(total), [m for m in self.members if m.iteration < total])

    def _close(self) -> None:
        self._each(lambda a: a.close_run.remote(), self.members)

    def _finish_members(self, stopped: str) -> list[dict]:
        return self._each(lambda a: a.finish.remote(stopped), self.members)

    def finish(self, stopped: str) -> dict:
        summary = super().finish(stopped)
        summary["runner"] = "ray"
        if self.started_ray:
            import ray

            ray.shutdown()
        return summary
