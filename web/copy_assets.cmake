# cmake -DSOURCE_DIR=web -DDEST_DIR=<build>/share/sculptor/web -P copy_assets.cmake
# The three.js files the viewer imports (web/viewer/index.html's import map): the module build
# (three.module.js imports three.core.js) and the addons for the camera and the downloads.
set(three_files
  build/three.module.js
  build/three.core.js
  examples/jsm/controls/OrbitControls.js
  examples/jsm/exporters/GLTFExporter.js
  examples/jsm/exporters/OBJExporter.js)
file(GLOB viewer_files ${SOURCE_DIR}/viewer/*)
file(MAKE_DIRECTORY ${DEST_DIR}/viewer)
foreach(f IN LISTS viewer_files)
  get_filename_component(name ${f} NAME)
  file(COPY_FILE ${f} ${DEST_DIR}/viewer/${name} ONLY_IF_DIFFERENT)
endforeach()
set(three_dir ${SOURCE_DIR}/node_modules/three)
foreach(rel IN LISTS three_files)
  if(NOT EXISTS ${three_dir}/${rel})
    # Leave no partial copy: `sculptor view` checks for these files and names the fix.
    file(REMOVE_RECURSE ${DEST_DIR}/three)
    message(STATUS "web: ${three_dir}/${rel} not found; run `cd web && npm ci` for `sculptor view`")
    return()
  endif()
endforeach()
foreach(rel IN LISTS three_files)
  string(REPLACE "build/" "" out ${rel})
  string(REPLACE "examples/jsm/" "addons/" out ${out})
  get_filename_component(out_dir ${DEST_DIR}/three/${out} DIRECTORY)
  file(MAKE_DIRECTORY ${out_dir})
  file(COPY_FILE ${three_dir}/${rel} ${DEST_DIR}/three/${out} ONLY_IF_DIFFERENT)
endforeach()
file(COPY_FILE ${three_dir}/LICENSE ${DEST_DIR}/three/LICENSE ONLY_IF_DIFFERENT)
