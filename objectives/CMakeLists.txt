add_library(tumbler_objectives
  lacey.cpp
  mixing_time.cpp
  angle_of_repose.cpp
  axial_transport.cpp
)
target_link_libraries(tumbler_objectives PUBLIC tumbler_engine Eigen3::Eigen PRIVATE tumbler_warnings)
