# TD3 on ACARoom-v0 (aca-gym train --algo td3). Keys = fields of aca_gym.train_config.TD3Config.
algo: td3
policy: MlpPolicy
net_arch: [256, 256]
learning_rate: 0.001
gamma: 0.99
batch_size: 256
buffer_size: 300000
learning_starts: 2000
train_freq: 1
gradient_steps: 1
tau: 0.005
policy_delay: 2
action_noise_std: 0.1
episode_seconds: 15.0
checkpoint_every: 25000
