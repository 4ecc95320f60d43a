//! exo-ecat-sim: the emulated EtherCAT segment on a network interface.

fn main() {}
