"""The paper's design-conditioned PPO policy for MUPS v2 (facts §9): observation frame, privileged
vector, networks, rewards, the vectorised training environment and the co-design policy."""
