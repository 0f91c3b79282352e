# quadland_controller: PID, hover controller, landing state machine. Eigen only (flight build).
file(GLOB QL_CONTROLLER_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT QL_CONTROLLER_SRC)
  set(QL_CONTROLLER_SRC ${PROJECT_SOURCE_DIR}/common/empty.cpp)
endif()
add_library(quadland_controller ${QL_CONTROLLER_SRC})
target_include_directories(quadland_controller PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_controller PUBLIC quadland_common)
