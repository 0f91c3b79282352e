# quadland_onboard: the onboard program's parts (MAVLink 2, UDP/serial links, camera input,
# the flight loop). Flight build: links the estimator, the controller, common and OpenCV
# (videoio for the camera) only, never Bullet or OSMesa.
file(GLOB QL_ONBOARD_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM QL_ONBOARD_SRC ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(quadland_onboard ${QL_ONBOARD_SRC})
target_include_directories(quadland_onboard PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_onboard PUBLIC quadland_flight quadland_estimator quadland_controller
                      quadland_common ${OpenCV_LIBS})
target_include_directories(quadland_onboard SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# quadland-onboard, built to build/quadland-onboard.
add_executable(quadland-onboard ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(quadland-onboard PRIVATE quadland_onboard CLI11::CLI11)
