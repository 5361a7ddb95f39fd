# SAC on ACARoom-v0 (aca-gym train --algo sac). Keys = fields of aca_gym.train_config.SACConfig.
# The pretrained agent (agents/pretrained/) was trained with exactly this file.
# The agent decides every 5 control steps (10 Hz; the shield still filters every 0.02 s step): in a pilot
# run this reached 93% training success after 35k decisions, where 50 Hz decisions (SAC or PPO) stayed
# below 10% after the same wall time.
algo: sac
policy: MlpPolicy
net_arch: [64, 64]
learning_rate: 0.001
gamma: 0.97
batch_size: 256
buffer_size: 300000
learning_starts: 1000
train_freq: 1
gradient_steps: 1
tau: 0.01
ent_coef: auto
episode_seconds: 10.0
action_repeat: 5
checkpoint_every: 10000
