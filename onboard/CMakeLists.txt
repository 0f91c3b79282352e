# quadland_mavlink: MAVLink 2 and the flight stack's bridge to the autopilot (also linked by the
# simulator, whose autopilot model talks to the same bridge).
add_library(quadland_mavlink mavlink.cpp mavlink_bridge.cpp)
target_include_directories(quadland_mavlink PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_mavlink PUBLIC quadland_flight)

# quadland_onboard: the onboard program's I/O (UDP/serial links, camera input, replay events).
# Flight build: links the flight stack, common and OpenCV (videoio for the camera) only, never
# Bullet or OSMesa.
add_library(quadland_onboard camera_input.cpp link.cpp replay_events.cpp)
target_include_directories(quadland_onboard PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_onboard PUBLIC quadland_mavlink quadland_flight ${OpenCV_LIBS})
target_include_directories(quadland_onboard SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# quadland-onboard, built to build/quadland-onboard.
add_executable(quadland-onboard ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(quadland-onboard PRIVATE quadland_onboard CLI11::CLI11)
set_target_properties(quadland-onboard PROPERTIES ENABLE_EXPORTS ON)  # named crash backtraces
