//! MCAP recording, reading, recovery and CSV export of mb2c topics
