"""What travels on Zenoh besides the data: the key scheme, the control plane, the batch form."""
