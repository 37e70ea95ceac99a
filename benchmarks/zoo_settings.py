"""RL Baselines3 Zoo's tuned hyperparameters (its hyperparams/dqn.yml and sac.yml), shared by the benchmarks."""

DQN_ZOO_MOUNTAIN_CAR = dict(
    learning_rate=4e-3,
    batch_size=128,
    buffer_size=10_000,
    learning_starts=1000,
    gamma=0.98,
    target_update_interval=600,
    train_freq=16,
    gradient_steps=8,
    exploration_fraction=0.2,
    exploration_final_eps=0.07,
    policy_kwargs=dict(net_arch=[256, 256]),
)
DQN_ZOO_LUNAR_LANDER = dict(
    learning_rate=6.3e-4,
    batch_size=128,
    buffer_size=50_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=250,
    train_freq=4,
    gradient_steps=2,
    exploration_fraction=0.12,
    exploration_final_eps=0.1,
    policy_kwargs=dict(net_arch=[256, 256]),
)
# SAC: the zoo's tuned MountainCarContinuous-v0 settings (gSDE) for the mountain cars; its
# defaults (with a 50k buffer) elsewhere.
SAC_ZOO_MOUNTAIN_CAR_CONTINUOUS = dict(
    learning_rate=3e-4,
    buffer_size=50_000,
    batch_size=512,
    ent_coef=0.1,
    train_freq=32,
    gradient_steps=32,
    gamma=0.9999,
    tau=0.01,
    learning_starts=0,
    use_sde=True,
    policy_kwargs=dict(log_std_init=-3.67, net_arch=[64, 64], use_expln=True),
)
