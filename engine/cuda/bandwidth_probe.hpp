#pragma once

namespace engine::cuda {

// Read + write bytes per second of a large device-to-device copy (median of 7).
double copy_bandwidth_bytes_per_second();

}  // namespace engine::cuda
