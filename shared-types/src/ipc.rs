//! iceoryx2 building blocks.
