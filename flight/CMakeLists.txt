# quadland_flight: the flight stack (flight_stack.h), the one loop around the estimator and the
# controller that both the simulator and the vehicle run. Flight build: no Bullet, no OSMesa.
add_library(quadland_flight flight_stack.cpp step_log.cpp)
target_include_directories(quadland_flight PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_flight PUBLIC quadland_estimator quadland_controller quadland_common)
