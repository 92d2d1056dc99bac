file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(sculptor ${cli_sources})
target_link_libraries(sculptor PRIVATE sculptor::model sculptor::render sculptor::anatomy sculptor::learning sculptor::eval sculptor::volume sculptor::registration sculptor::api CLI11::CLI11)
set_target_properties(sculptor PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
