"""The learning environments: the paper reward (:mod:`~hev_sim.envs.reward`), the env config,
observation normalisation and episode summaries (:mod:`~hev_sim.envs.config`), the Gymnasium
``HevEnv`` (:mod:`~hev_sim.envs.hev_env`) and the batched ``VecHevEnv`` (:mod:`~hev_sim.envs.vec_env`)."""
