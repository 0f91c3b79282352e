# quadland_sim: scene loading, Bullet vehicle dynamics, motors, autopilot, IMU, wind, OSMesa
# camera. The only target that links Bullet and OSMesa.
file(GLOB QL_SIM_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT QL_SIM_SRC)
  set(QL_SIM_SRC ${PROJECT_SOURCE_DIR}/common/empty.cpp)
endif()
add_library(quadland_sim ${QL_SIM_SRC})
target_include_directories(quadland_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(quadland_sim SYSTEM PRIVATE ${BULLET_INCLUDE_DIRS})
target_link_libraries(quadland_sim PUBLIC quadland_mavlink quadland_flight quadland_estimator quadland_controller
                      nlohmann_json::nlohmann_json
                      PRIVATE ${BULLET_LIBRARIES} PkgConfig::OSMESA Threads::Threads)
