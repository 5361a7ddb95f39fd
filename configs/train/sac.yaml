# SAC on ACARoom-v0 (aca-gym train --algo sac). Keys = fields of aca_gym.train_config.SACConfig.
algo: sac
policy: MlpPolicy
net_arch: [256, 256]
learning_rate: 0.0003
gamma: 0.99
batch_size: 256
buffer_size: 300000
learning_starts: 2000
train_freq: 1
gradient_steps: 1
tau: 0.005
ent_coef: auto
episode_seconds: 15.0
checkpoint_every: 25000
