# quadland_estimator: board and camera models, marker detection, VBPEA, VBHEA, fusion.
# Links OpenCV, Eigen and yaml-cpp only (flight build).
file(GLOB QL_ESTIMATOR_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT QL_ESTIMATOR_SRC)
  set(QL_ESTIMATOR_SRC ${PROJECT_SOURCE_DIR}/common/empty.cpp)
endif()
add_library(quadland_estimator ${QL_ESTIMATOR_SRC})
target_include_directories(quadland_estimator PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(quadland_estimator PUBLIC quadland_common ${OpenCV_LIBS})
target_include_directories(quadland_estimator SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
