//! D3QN agent: network, replay, exploration, learner.
