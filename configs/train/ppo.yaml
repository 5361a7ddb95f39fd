# PPO on ACARoom-v0 (aca-gym train --algo ppo). Keys = fields of aca_gym.train_config.PPOConfig.
algo: ppo
policy: MlpPolicy
net_arch: [64, 64]
learning_rate: 0.0003
gamma: 0.99
batch_size: 256
n_steps: 1024
n_epochs: 5
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
episode_seconds: 15.0
checkpoint_every: 50000
