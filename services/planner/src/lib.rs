//! The planner service: rule-based, random shooting, CEM and MPPI over a rollout model
