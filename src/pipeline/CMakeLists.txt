facetween_add_module(pipeline
  SOURCES resources.cpp prepare.cpp frame_engine.cpp in_photo.cpp outputs.cpp report.cpp morph_job.cpp
          fit_job.cpp batch_manifest.cpp batch.cpp face_parts.cpp part_textures.cpp
  PUBLIC facetween::io facetween::landmarks facetween::model facetween::fit facetween::texture
         facetween::animate facetween::render facetween::morph facetween::export
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads opencv_imgproc
  INTERNAL facetween::cv_private)
