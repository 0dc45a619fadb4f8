//! iceoryx2 glue: typed publish-subscribe with paired events, batched f32 sample services, deadlines
