//! Rule-based policy, exploration, the paper's reward and the KPIs
