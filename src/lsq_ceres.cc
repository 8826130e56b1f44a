// Placeholder: replaced by the Ceres shim.
