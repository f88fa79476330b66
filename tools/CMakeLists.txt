# One thin executable per tools/gf-*.cpp: parse flags, read, call libgf, write.
file(GLOB GF_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gf-*.cpp)
foreach(src ${GF_TOOL_SOURCES})
  get_filename_component(tool ${src} NAME_WE)
  if(tool STREQUAL "gf-view" AND NOT GF_VIEW_ENABLED)
    continue()  # lib/CMakeLists.txt said why
  endif()
  add_executable(${tool} ${src})
  target_link_libraries(${tool} PRIVATE gf CLI11::CLI11)
  if(tool STREQUAL "gf-view")
    target_link_libraries(${tool} PRIVATE gf_view)
  endif()
  install(TARGETS ${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
