//! The one codec of mb2c: bincode 2.0.1 behind encode/decode
