# quadland_common: configuration reading, frames and poses, the camera model, seeded random streams.
# Links Eigen and yaml-cpp only; part of the flight build.
add_library(quadland_common camera_model.cpp config.cpp crash_report.cpp geometry.cpp output_file.cpp schema.cpp)
target_include_directories(quadland_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_common PUBLIC Eigen3::Eigen yaml-cpp)
