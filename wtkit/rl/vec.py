"""Perception batched over environments: one detector forward pass per vector step.

With yolo perception the detector's forward pass is most of a step's cost (about 70 % on a 2-core
CPU, ``benchmarks/results/env.json``), and a convolutional network on a CPU does more per image in a
batch than one image at a time. The environments here live in one process and share one detector:
each vector step first flies every environment's action and captures its frame
(:meth:`~wtkit.rl.env.TurbineInspectionEnv.prepare_step`), then runs the detector once on all
frames, then finishes every step with its detections. Everything else is the environment's own
``step``: every wrapper (Monitor, trajectory recorder, episode log) sees an ordinary step, and the
results are those of the unbatched path up to the detector's floating-point rounding, which depends
on the batch size (boxes agree within about 1e-4 px; ``tests/rl/test_rl_vec.py``).

- :class:`BatchedPerceptionVecEnv`: a stable-baselines3 ``DummyVecEnv`` for training.
- :class:`GroupedVecEnv`: such groups of environments in worker processes, one per core.
- :func:`run_vec_episodes`: evaluation or validation episodes flown by the environments of a vector
  env; episode ``k`` of the stream is the same episode whichever environment flies it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from wtkit.rl import ENV_ID
from wtkit.rl.perception import detect_frames


def _perceive_batch(envs: Sequence[Any], actions: Sequence[int], detector: Any, threads: int) -> None:
    """First half of one step of every env in ``envs``: fly, capture, and one batched detection."""
    frames = [env.unwrapped.prepare_step(int(a)) for env, a in zip(envs, actions, strict=True)]
    need = [i for i, f in enumerate(frames) if f is not None]
    if need:
        if detector is None:
            raise RuntimeError("yolo perception in a batched vector env needs its detector")
        for i, det in zip(need, detect_frames(detector, [frames[i] for i in need], threads), strict=True):
            envs[i].unwrapped.provide_detections(det)


class BatchedPerceptionVecEnv(DummyVecEnv):
    """In-process environments whose detector runs once per vector step on all their frames.

    Args:
        env_fns: environment factories (as for ``DummyVecEnv``); with yolo perception the
            environments should share one detector (``gymnasium.make(..., detector=shared)``).
        detector: that detector (None: the first environment's, ``env.unwrapped.detector``).
        threads: torch threads of the batched forward pass (0: every core).
    """

    def __init__(self, env_fns: list[Callable[[], Any]], detector: Any = None, threads: int = 0) -> None:
        super().__init__(env_fns)
        self.detector = detector if detector is not None else self.envs[0].unwrapped.detector
        self.threads = int(threads)

    def step_wait(self) -> Any:
        _perceive_batch(self.envs, self.actions, self.detector, self.threads)
        return super().step_wait()

    def reset_each(self, seeds: Sequence[int | None], options: Sequence[dict[str, Any]]) -> Any:
        """``reset()`` with a seed and reset options per environment (None and ``{}``: none), the next
        reset's as ``seed()`` and ``set_options()`` would set them (a :class:`GroupedVecEnv` worker's)."""
        self._seeds, self._options = list(seeds), list(options)
        return self.reset()


def _group_worker(remote: Any, parent_remote: Any, payload: Any) -> None:
    """A worker process: one :class:`BatchedPerceptionVecEnv` of its environments, driven by ``remote``."""
    parent_remote.close()
    env_fns, make_detector, threads = payload.var
    detector = make_detector() if make_detector is not None else None
    venv = BatchedPerceptionVecEnv([functools.partial(fn, detector) for fn in env_fns], detector, threads)
    try:
        while True:
            try:
                cmd, data = remote.recv()
            except EOFError:
                break
            if cmd == "step":
                venv.step_async(np.asarray(data))
                remote.send((*venv.step_wait(), list(venv.reset_infos)))
            elif cmd == "reset":
                obs = venv.reset_each(data[0], data[1])
                remote.send((obs, list(venv.reset_infos)))
            elif cmd == "env_method":
                name, args, kwargs, idx = data
                remote.send(venv.env_method(name, *args, indices=idx, **kwargs))
            elif cmd == "get_attr":
                remote.send(venv.get_attr(data[0], indices=data[1]))
            elif cmd == "set_attr":
                remote.send(venv.set_attr(data[0], data[1], indices=data[2]))
            elif cmd == "is_wrapped":
                remote.send(venv.env_is_wrapped(data[0], indices=data[1]))
            elif cmd == "get_spaces":
                remote.send((venv.observation_space, venv.action_space, venv.num_envs))
            elif cmd == "close":
                remote.send(None)
                break
            else:
                raise NotImplementedError(cmd)
    finally:
        venv.close()
        remote.close()


class GroupedVecEnv(VecEnv):
    """Environments in worker processes, each worker batching its group's perception.

    On a CPU, parallel processes use the cores without the synchronisation cost of a
    multi-threaded forward pass (which, when anything else runs on the machine, can take 20 times
    longer than the single-threaded one); inside each worker a
    :class:`BatchedPerceptionVecEnv` runs its environments' detector once per vector step on one
    thread. Environment ``i`` lives in worker ``i // per_worker``; results, seeds and ``env_method``
    calls are those of the same environments in one :class:`BatchedPerceptionVecEnv`.

    Args:
        env_fns: factories ``fn(detector) -> env`` (the worker's shared detector, or None).
        workers: worker processes (at most ``len(env_fns)``; the environments are split evenly).
        make_detector: builds the detector in each worker (None: oracle perception).
        threads: torch threads of each worker's forward pass.
    """

    def __init__(
        self,
        env_fns: list[Callable[[Any], Any]],
        workers: int,
        make_detector: Callable[[], Any] | None = None,
        threads: int = 1,
    ) -> None:
        import multiprocessing as mp

        from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

        n = len(env_fns)
        workers = max(1, min(int(workers), n))
        bounds = [round(k * n / workers) for k in range(workers + 1)]
        self._slices = [(bounds[k], bounds[k + 1]) for k in range(workers)]
        ctx = mp.get_context("spawn")
        self.remotes, self._work_remotes = zip(*[ctx.Pipe() for _ in range(workers)], strict=True)
        self.processes = []
        for (a, b), work, remote in zip(self._slices, self._work_remotes, self.remotes, strict=True):
            payload = CloudpickleWrapper((env_fns[a:b], make_detector, threads))
            proc = ctx.Process(target=_group_worker, args=(work, remote, payload), daemon=True)
            proc.start()
            self.processes.append(proc)
            work.close()
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space, _ = self.remotes[0].recv()
        super().__init__(n, observation_space, action_space)
        self.waiting = False
        self.closed = False

    def _where(self, indices: Any) -> list[tuple[int, list[int], list[int]]]:
        """(worker, global indices, local indices) of ``indices``, worker by worker."""
        out = []
        for w, (a, b) in enumerate(self._slices):
            mine = [i for i in self._get_indices(indices) if a <= i < b]
            if mine:
                out.append((w, mine, [i - a for i in mine]))
        return out

    def step_async(self, actions: np.ndarray) -> None:
        for remote, (a, b) in zip(self.remotes, self._slices, strict=True):
            remote.send(("step", np.asarray(actions)[a:b]))
        self.waiting = True

    def step_wait(self) -> Any:
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs = np.concatenate([r[0] for r in results])
        rews = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        self.reset_infos = [info for r in results for info in r[4]]  # the new episodes' (after a done)
        return obs, rews, dones, infos

    def reset(self) -> Any:
        for remote, (a, b) in zip(self.remotes, self._slices, strict=True):
            remote.send(("reset", (self._seeds[a:b], self._options[a:b])))
        results = [remote.recv() for remote in self.remotes]
        self.reset_infos = [info for r in results for info in r[1]]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([r[0] for r in results])

    def _call(self, cmd: str, make: Callable[[list[int]], Any], indices: Any) -> list[Any]:
        where = self._where(indices)
        for w, _, local in where:
            self.remotes[w].send((cmd, make(local)))
        got: dict[int, Any] = {}
        for w, glob, _ in where:
            got.update(zip(glob, self.remotes[w].recv(), strict=True))
        return [got[i] for i in self._get_indices(indices)]

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        return self._call("env_method", lambda local: (method_name, method_args, method_kwargs, local), indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return self._call("get_attr", lambda local: (attr_name, local), indices)

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for w, _, local in self._where(indices):
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
            self.remotes[w].recv()

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
        return self._call("is_wrapped", lambda local: (wrapper_class, local), indices)

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for remote in self.remotes:
            remote.send(("close", None))
        for remote in self.remotes:
            try:
                remote.recv()
            except EOFError:
                pass
        for proc in self.processes:
            proc.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True


def env_workers(n_envs: int) -> int:
    """Worker processes for ``n_envs`` environments: one per CPU core, at most one per environment."""
    import os

    return max(1, min(int(n_envs), os.cpu_count() or 1))


def grouped_inspection_envs(n_envs: int, perception: str, weights: Any, env_cfg: Any) -> GroupedVecEnv:
    """``n_envs`` plain inspection environments in :func:`env_workers` processes, each batching its
    environments' detector (for evaluation and validation)."""
    from wtkit.rl.sensing import make_detector

    fn = functools.partial(inspection_env, perception=perception, weights=weights, config=env_cfg)
    make = functools.partial(make_detector, weights, env_cfg) if perception == "yolo" else None
    return GroupedVecEnv([fn] * n_envs, env_workers(n_envs), make, threads=1)


def inspection_env(detector: Any = None, **kwargs: Any) -> Any:
    """``gymnasium.make("wtkit/TurbineInspection-v0", detector=detector, **kwargs)``: an environment
    factory for :class:`GroupedVecEnv` (``functools.partial(inspection_env, perception=..., ...)``)."""
    import gymnasium

    import wtkit.rl  # noqa: F401  (registers the env)

    return gymnasium.make(ENV_ID, detector=detector, **kwargs)


def run_vec_episodes(
    venv: Any,
    policy: Callable[[np.ndarray], np.ndarray] | Sequence[Callable[[np.ndarray], int]],
    episodes: int,
    stream: int,
    on_episode: Callable[[int, list[dict[str, Any]], float], None],
) -> None:
    """Fly episodes ``0 .. episodes-1`` of seed stream ``stream`` in a vector env (a
    :class:`BatchedPerceptionVecEnv` or :class:`GroupedVecEnv` of inspection environments).

    Each environment is pointed at the next unflown episode when it starts one
    (``seek_episode``), so its automatic reset at the end starts that episode; episode k is the same
    episode whichever environment flies it. Environments that run out of episodes fly on until the
    last episode ends (their extra episodes are discarded).

    Args:
        venv: the vector env (its state is reset).
        policy: a batch policy (observations ``(n, obs_dim)`` -> actions ``(n,)``, e.g. a greedy DQN),
            or one single-observation policy per environment (the scripted controller keeps state
            within an episode).
        episodes, stream: which episodes.
        on_episode: called as each episode ends with (k, infos, return): ``infos`` are the reset info
            followed by every step's info.
    """
    n = venv.num_envs
    per_env = list(policy) if isinstance(policy, Sequence) else None
    if per_env is not None and len(per_env) != n:
        raise ValueError(f"run_vec_episodes: {len(per_env)} policies for {n} environments")
    for i in range(n):
        venv.env_method("seek_episode", stream, i, indices=[i])
    obs = venv.reset()
    current = list(range(n))  # the episode each env flies
    pointed = [n + i for i in range(n)]  # the episode its automatic reset starts
    for i in range(n):
        venv.env_method("seek_episode", stream, pointed[i], indices=[i])
    next_k = 2 * n
    infos: list[list[dict[str, Any]]] = [[dict(info)] for info in venv.reset_infos]
    rets = [0.0] * n
    while min(current) < episodes:
        if per_env is None:
            actions = np.asarray(policy(obs)).reshape(n)  # type: ignore[operator]
        else:
            actions = np.asarray([int(p(o)) for p, o in zip(per_env, obs, strict=True)])
        obs, rewards, dones, step_infos = venv.step(actions)
        for i in range(n):
            if current[i] < episodes:
                rets[i] += float(rewards[i])
                infos[i].append(step_infos[i])
            if dones[i]:
                if current[i] < episodes:
                    on_episode(current[i], infos[i], rets[i])
                current[i], pointed[i] = pointed[i], next_k
                next_k += 1
                venv.env_method("seek_episode", stream, pointed[i], indices=[i])
                infos[i], rets[i] = [dict(venv.reset_infos[i])], 0.0
